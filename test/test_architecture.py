"""The package's one structural rule, checked: the core never imports ROS, and no
subpackage imports one that sits below it in the layering of ``uvg_ros/__init__.py``.

Two checks, one by running code and one by reading it: importing every core module in a
fresh interpreter must leave rclpy, rosidl and the message package out of
``sys.modules`` (this also catches a ROS import hidden behind another package), and the
import statements of every module, function-local ones included, must respect the
layers (this also catches an import that only runs on some code path).
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "uvg_ros"

#: Subpackages in layering order: each may import itself and those before it.
LAYERS = ("model", "sim", "metrics", "estimation", "io", "optim", "control", "gait",
          "design", "benchmark", "robustness", "report", "ros", "cli")
CORE = LAYERS[: LAYERS.index("ros")]
#: Modules every layer may import.
SHARED = {"uvg_ros", "uvg_ros.errors", "uvg_ros.settings", "uvg_ros.progress",
          "uvg_ros.parallel"}
#: Top-level modules that are ROS itself (the PyPI wheels' packages and our messages).
ROS_ROOTS = ("rclpy", "rosidl", "rcl_interfaces", "rmw", "uvg_ros_msgs", "std_msgs",
             "sensor_msgs", "geometry_msgs", "visualization_msgs", "rosgraph_msgs",
             "builtin_interfaces", "ament_index_python")
#: What the offline ROS modules may still load: the ament index reader is plain Python
#: that finds files, and works without a ROS environment.
OFFLINE_ALLOWED = {"ament_index_python"}
#: ROS modules that must work without a ROS environment (offline analysis, parameters).
ROS_OFFLINE = ("uvg_ros.ros.topics", "uvg_ros.ros.node_params", "uvg_ros.ros.node_settings",
               "uvg_ros.ros.rosenv",
               "uvg_ros.ros.bag", "uvg_ros.ros.analyze", "uvg_ros.ros.run_description",
               "uvg_ros.ros.live", "uvg_ros.ros.graph")
#: The ROS wing's own layering, by role: each group may import itself and the groups
#: before it. graph/ is the loop's rules and the start-up state without ROS; then what
#: describes a run (topics, parameters, the ROS environment, the run's description, the
#: wire layouts, rclpy workarounds); bag/ writes and reads recordings; the offline and
#: live tools on top of them; the nodes; launch/, which starts and watches them.
ROS_GROUPS = (
    ("graph", ("uvg_ros.ros.graph",)),
    ("description", ("uvg_ros.ros.topics", "uvg_ros.ros.node_settings",
                     "uvg_ros.ros.node_params", "uvg_ros.ros.rosenv",
                     "uvg_ros.ros.run_description", "uvg_ros.ros.teardown",
                     "uvg_ros.ros.fixed_layout", "uvg_ros.ros.compat",
                     "uvg_ros.ros.output_paths", "uvg_ros.ros.sensor_wire")),
    ("bag", ("uvg_ros.ros.bag",)),
    ("tools", ("uvg_ros.ros.analyze", "uvg_ros.ros.live")),
    ("nodes", ("uvg_ros.ros.nodes",)),
    ("launch", ("uvg_ros.ros.launch",)),
)
#: ROS groups that import no ROS at all, function-local imports included.
ROS_FREE_GROUPS = ("graph", "bag")


def module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules_of(layer: str) -> list[str]:
    return sorted(module_name(p) for p in (PACKAGE / layer).rglob("*.py")
                  if p.name != "__main__.py")


def imported(source: str, module: str, is_package: bool = False) -> set[str]:
    """Absolute names of every module that ``source`` (of module ``module``) imports,
    anywhere in it, relative imports resolved."""
    package = module if is_package else module.rpartition(".")[0]
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = parts[: len(parts) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names.add(mod)
            # `from uvg_ros.model import params` imports the module uvg_ros.model.params
            names.update(f"{mod}.{alias.name}" for alias in node.names)
    return names


def layer_of(name: str) -> str | None:
    parts = name.split(".")
    if parts[0] != "uvg_ros" or len(parts) < 2 or parts[1] not in LAYERS:
        return None
    return parts[1]


def loaded_after_import(modules) -> list[str]:
    """Top-level names in sys.modules after importing ``modules`` in a fresh interpreter."""
    code = ("import importlib, json, sys\n"
            f"for m in {list(modules)!r}: importlib.import_module(m)\n"
            "print(json.dumps(sorted({n.split('.')[0] for n in sys.modules})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO)
    return json.loads(out.stdout)


def test_every_subpackage_is_in_the_layering():
    found = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    assert found == set(LAYERS)


def test_the_core_imports_without_ros():
    core = [m for layer in CORE for m in modules_of(layer)]
    assert "uvg_ros.sim.simulator" in core and "uvg_ros.optim.collocation" in core
    loaded = loaded_after_import(core)
    assert "casadi" in loaded  # the import really happened
    assert not [r for r in ROS_ROOTS if r in loaded]


def test_offline_ros_modules_import_without_rclpy():
    loaded = loaded_after_import(ROS_OFFLINE)
    assert "mcap" in loaded  # the import really happened
    assert not [r for r in ROS_ROOTS if r in loaded and r not in OFFLINE_ALLOWED]


def violations(layer: str, module: str, names: set[str]) -> list[str]:
    allowed = set(LAYERS[: LAYERS.index(layer) + 1])
    wrong = []
    for name in sorted(names):
        root = name.split(".")[0]
        if layer in CORE and root in ROS_ROOTS:
            wrong.append(f"{module} imports ROS: {name}")
        if root != "uvg_ros" or name in SHARED or ".".join(name.split(".")[:2]) in SHARED:
            continue
        target = layer_of(name)
        if target is None and name.split(".")[1] not in {"errors", "settings"}:
            wrong.append(f"{module} imports {name}, which is in no layer")
        elif target is not None and target not in allowed:
            wrong.append(f"{module} imports {name} ({target} comes after {layer} in the layering)")
    return wrong


@pytest.mark.parametrize("layer", LAYERS)
def test_no_module_imports_a_layer_below_its_own(layer):
    wrong = []
    for path in sorted((PACKAGE / layer).rglob("*.py")):
        module = module_name(path)
        wrong += violations(layer, module, imported(path.read_text(), module,
                                                    path.name == "__init__.py"))
    assert not wrong, "\n".join(wrong)


def ros_group(name: str) -> int | None:
    """The index in ROS_GROUPS of module ``name`` (None: not a ROS module, or ``ros``
    itself)."""
    for index, (_group, prefixes) in enumerate(ROS_GROUPS):
        if any(name == p or name.startswith(p + ".") for p in prefixes):
            return index
    return None


def ros_violations(module: str, names: set[str]) -> list[str]:
    own = ros_group(module)
    if own is None:
        return [f"{module} is in no group of ROS_GROUPS"]
    group = ROS_GROUPS[own][0]
    wrong = []
    for name in sorted(names):
        if group in ROS_FREE_GROUPS and name.split(".")[0] in ROS_ROOTS:
            wrong.append(f"{module} ({group}/, no ROS) imports {name}")
        target = ros_group(name)
        if target is not None and target > own:
            wrong.append(f"{module} ({group}) imports {name} ({ROS_GROUPS[target][0]} comes "
                         f"after {group})")
    return wrong


def test_the_ros_wing_respects_its_own_layering():
    wrong = []
    for path in sorted((PACKAGE / "ros").rglob("*.py")):
        module = module_name(path)
        if module == "uvg_ros.ros":
            continue
        wrong += ros_violations(module, imported(path.read_text(), module,
                                                path.name == "__init__.py"))
    assert not wrong, "\n".join(wrong)


def test_the_ros_layer_check_catches_a_wrong_way_import_and_rclpy_in_graph():
    names = imported("def f():\n    from uvg_ros.ros.launch import launcher\n"
                     "    import rclpy\n", "uvg_ros.ros.graph.x")
    assert len(ros_violations("uvg_ros.ros.graph.x", names)) == 3  # launch, launcher, rclpy
    assert ros_violations("uvg_ros.ros.launch.x", names) == []
    assert ros_violations("uvg_ros.ros.elsewhere", set()) == [
        "uvg_ros.ros.elsewhere is in no group of ROS_GROUPS"]


def test_the_layer_check_catches_hidden_imports():
    """A function-local relative import of the simulator in a model module, and a lazy
    rclpy import in a metrics module, are both caught; the allowed direction is not."""
    source = "def f():\n    from ..sim import simulator\n    import rclpy.node\n"
    names = imported(source, "uvg_ros.model.x")
    assert {"uvg_ros.sim", "uvg_ros.sim.simulator", "rclpy.node"} <= names
    assert len(violations("model", "uvg_ros.model.x", names)) == 3
    assert [w for w in violations("metrics", "uvg_ros.metrics.x", names) if "ROS" in w]
    assert violations("ros", "uvg_ros.ros.x", names) == []


def test_a_command_imports_only_its_own_module():
    """``uvg-ros run`` and ``--help`` do not load the plotting, the optimiser's solver
    or Dask (~0.8 s of imports per command before ``cli.main`` went lazy)."""
    code = ("import sys\nfrom uvg_ros.cli.main import build_parser\n"
            "build_parser(['run', '--help'][:{n}])\n"
            "print(' '.join(sorted(m for m in ('matplotlib', 'distributed', "
            "'uvg_ros.optim.solve', 'uvg_ros.ros.launch.launcher', 'uvg_ros.cli.walk') "
            "if m in sys.modules)))")
    loaded = {n: subprocess.run([sys.executable, "-c", code.replace("{n}", str(n))],
                                capture_output=True, text=True, check=True).stdout.split()
              for n in (0, 1)}
    assert loaded == {0: [], 1: ["uvg_ros.ros.launch.launcher"]}


def test_the_analyze_exit_code_in_the_help_is_analyzes_own():
    from uvg_ros.cli.main import ANALYZE_PARTIAL
    from uvg_ros.ros.analyze import PARTIAL

    assert ANALYZE_PARTIAL == PARTIAL
