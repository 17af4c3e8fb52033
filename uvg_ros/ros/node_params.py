"""Parameters of every node, as data (no rclpy), and checks of ROS 2 parameter files.

Each node declares the parameters listed here with ROS 2 descriptors (type, range,
description; see ``uvg_ros.ros.nodes.common``), so ``ros2 param describe`` shows them and a
wrong file fails at start-up. ``uvg-ros run`` checks a whole file against the same
tables before starting any process (:func:`check_run_file`), so a typo costs one line
and no start-up time. A node whose parameters are a library settings dataclass takes
them from its fields (:func:`settings_params`: the NMPC node, ``NmpcSettings``), so
defaults, descriptions and ranges are written once.

Parameter files are ordinary ROS 2 YAML::

    /**:                        # every node of the run
      ros__parameters: {biped_file: biped.yaml, a_star_deg: -0.7, controller: uvg}
    biped_sim:
      ros__parameters: {control_period: 0.001, steps: 10}

``controller`` (in ``/**``) names the controller node the run starts,
``<controller>_controller``; swapping controllers is a change of this one value plus
that node's section (``config/nmpc.yaml``).

Every error is a ``ParameterError`` whose one-line message names the file, the node
and the parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from uvg_ros.control.nmpc import NmpcSettings
from uvg_ros.control.uvg import UvgSettings
from uvg_ros.errors import ParameterError
from uvg_ros.ros.graph.sim_start import check_a_star
from uvg_ros.ros.node_settings import (
    BipedSimSettings,
    CotMonitorSettings,
    LiveViewSettings,
    ModeManagerSettings,
    NmpcNodeSettings,
    RecorderSettings,
    StateEstimatorSettings,
    UvgNodeSettings,
    WalkCommanderSettings,
)
from uvg_ros.settings import described

try:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
except ImportError:  # no ROS 2 here: files are looked up in the working directory only
    PackageNotFoundError, get_package_share_directory = LookupError, None

KINDS = ("bool", "int", "double", "string", "double_array", "string_array")


@dataclass(frozen=True)
class Param:
    """One declared parameter. ``range`` (inclusive) applies to numbers and to every
    element of a double array; ``choices`` to strings; ``lengths`` to arrays."""

    name: str
    kind: str
    default: object
    description: str
    range: tuple | None = None
    choices: tuple | None = None
    lengths: tuple | None = None

    def check(self, value, where: str = ""):
        """``value`` converted to this parameter's type, or ParameterError."""
        label = f"{where}parameter '{self.name}'"
        kind = self.kind
        if kind == "bool":
            if not isinstance(value, bool):
                raise ParameterError(f"{label} must be true or false (got {value!r})")
            return value
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(f"{label} must be an integer (got {value!r})")
            self._in_range(value, label)
            return value
        if kind == "double":
            value = self._double(value, label)
            self._in_range(value, label)
            return value
        if kind == "string":
            if not isinstance(value, str):
                raise ParameterError(f"{label} must be a string (got {value!r})")
            if self.choices and value not in self.choices:
                raise ParameterError(f"{label} must be one of {', '.join(self.choices)} "
                                     f"(got {value!r})")
            return value
        if not isinstance(value, (list, tuple)):
            raise ParameterError(f"{label} must be a list (got {value!r})")
        if self.lengths is not None and len(value) not in self.lengths:
            counts = " or ".join(str(n) for n in self.lengths)
            raise ParameterError(f"{label} must have {counts} entries (got {len(value)})")
        if kind == "double_array":
            out = [self._double(v, f"{label}[{i}]") for i, v in enumerate(value)]
            for i, v in enumerate(out):
                self._in_range(v, f"{label}[{i}]")
            return out
        for i, v in enumerate(value):
            if not isinstance(v, str):
                raise ParameterError(f"{label}[{i}] must be a string (got {v!r})")
        return list(value)

    @staticmethod
    def _double(value, label):
        # ROS 2 parameter files are typed: 1 is an integer, 1.0 a double.
        if isinstance(value, bool) or not isinstance(value, float):
            hint = f" (write {value}.0)" if isinstance(value, int) and \
                not isinstance(value, bool) else ""
            raise ParameterError(f"{label} must be a double{hint} (got {value!r})")
        if not math.isfinite(value):
            raise ParameterError(f"{label} must be finite (got {value!r})")
        return value

    def _in_range(self, value, label):
        if self.range is not None:
            lo, hi = self.range
            if not lo <= value <= hi:
                raise ParameterError(f"{label} must be in [{lo:g}, {hi:g}] (got {value:g})")


# --------------------------------------------------------------------------- tables


def settings_params(cls) -> tuple[Param, ...]:
    """One Param per described field of the settings dataclass ``cls``
    (``uvg_ros.settings.setting``): name, default, description, range, choices and
    lengths from the field; the ROS 2 type from the field's annotation."""
    out = []
    for f in described(cls):
        meta = f.metadata
        default = list(f.default) if isinstance(f.default, tuple) else f.default
        out.append(Param(f.name, _kind(f.name, f.type, default), default,
                         meta["description"], range=meta["range"], choices=meta["choices"],
                         lengths=meta["lengths"]))
    return tuple(out)


#: ROS 2 parameter types by a settings field's annotation.
_ANNOTATION_KINDS = {"bool": "bool", "int": "int", "float": "double", "str": "string",
                     "tuple[float, ...]": "double_array", "tuple[str, ...]": "string_array"}


def _kind(name: str, annotation, default) -> str:
    kind = _ANNOTATION_KINDS.get(annotation if isinstance(annotation, str)
                                 else getattr(annotation, "__name__", ""))
    if kind is not None:
        return kind
    # a bare ``tuple`` annotation (the library's settings): the default's elements say
    if isinstance(default, list) and default and all(isinstance(v, float) for v in default):
        return "double_array"
    if isinstance(default, list) and default and all(isinstance(v, str) for v in default):
        return "string_array"
    raise TypeError(f"setting {name!r}: no ROS 2 parameter type for {annotation!r}")


BIPED_SIM = settings_params(BipedSimSettings)
#: The UVG node: its own parameters, then UvgSettings' fields (the torso damping).
UVG_CONTROLLER = settings_params(UvgNodeSettings) + settings_params(UvgSettings)
#: NMPC tracking a TOPT trajectory: the node's own parameters, then NmpcSettings' fields.
NMPC_CONTROLLER = settings_params(NmpcNodeSettings) + settings_params(NmpcSettings)
#: The mode manager: a controller node that runs UVG at the commanded speeds.
MODE_MANAGER = settings_params(ModeManagerSettings) + settings_params(UvgSettings)
#: The node that plays a command schedule on /walk_command.
WALK_COMMANDER = settings_params(WalkCommanderSettings)
COT_MONITOR = settings_params(CotMonitorSettings)
STATE_ESTIMATOR = settings_params(StateEstimatorSettings)
#: The node that makes /biped_state of the sensors in biped_sim's hardware profile.
ESTIMATOR = "state_estimator"
RECORDER = settings_params(RecorderSettings)
LIVE_VIEW = settings_params(LiveViewSettings)
EXECUTOR = next(p for p in BIPED_SIM if p.name == "executor")

#: Controller name -> node name.
CONTROLLERS = {"uvg": "uvg_controller", "nmpc": "nmpc_controller", "modes": "mode_manager"}
#: The controller of a run with speed commands, and the node that plays them.
MODES_CONTROLLER, COMMANDER = "modes", "walk_commander"

#: Node name -> its parameters.
NODES = {"biped_sim": BIPED_SIM, "uvg_controller": UVG_CONTROLLER,
         "nmpc_controller": NMPC_CONTROLLER, "mode_manager": MODE_MANAGER,
         COMMANDER: WALK_COMMANDER,
         "cot_monitor": COT_MONITOR, "recorder": RECORDER, ESTIMATOR: STATE_ESTIMATOR}

#: Keys every node accepts (rclpy declares them itself) and keys of the run, not a node.
BUILTIN_KEYS = {"use_sim_time"}
RUN_KEYS = {"controller": Param("controller", "string", "uvg",
                                "controller of the run: starts node <controller>_controller"),
            "compose": Param("compose", "bool", False,
                             "biped_sim and the controller as nodes on one executor in one "
                             "process (nodes.control_loop); false: a process each, as "
                             "deployed")}


def spec(node: str) -> dict[str, Param]:
    return {p.name: p for p in NODES[node]}


# --------------------------------------------------------------------------- files


@dataclass
class RunFile:
    """A checked parameter file: the controller and each node's values (defaults
    filled in); ``path`` absolute."""

    path: Path
    controller: str
    values: dict  # node -> {name: value}
    compose: bool = False  # biped_sim and the controller in one process
    hardware: bool = False  # biped_sim's hardware profile: the state_estimator runs too

    @property
    def nodes(self) -> list[str]:
        estimator = [ESTIMATOR] if self.hardware else []
        commander = [COMMANDER] if self.controller == MODES_CONTROLLER else []
        return ["recorder", "cot_monitor", CONTROLLERS[self.controller], *estimator,
                *commander, "biped_sim"]


#: Top-level keys every biped design file has (``uvg_ros.model.params``) and no ROS 2
#: parameter file does (its keys are node names): how a design given for a run's
#: parameters is recognised.
BIPED_DESIGN_KEYS = frozenset({"gravity", "femur", "tibia"})


def read_params_file(path) -> dict:
    """The YAML of a ROS 2 parameter file as {section: {key: value}}, checked for shape."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ParameterError(f"{path}: no such parameter file") from None
    except OSError as err:
        raise ParameterError(f"{path}: cannot read ({err.strerror})") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise ParameterError(f"{path}: not valid YAML{where}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ParameterError(f"{path}: expected a mapping of node names to ros__parameters")
    if BIPED_DESIGN_KEYS <= set(data):
        raise ParameterError(f"{path}: a biped design file, not a ROS 2 parameter file (a "
                             "run's file, e.g. config/uvg.yaml, names it as biped_file)")
    sections = {}
    for section, body in data.items():
        if not isinstance(body, dict) or set(body) != {"ros__parameters"} or \
                not isinstance(body["ros__parameters"], (dict, type(None))):
            raise ParameterError(f"{path}: section '{section}' must hold exactly one key, "
                                 "ros__parameters, with a mapping of parameters")
        sections[str(section)] = _flatten(body["ros__parameters"] or {})
    return sections


def _flatten(mapping, prefix=""):
    """Nested parameter mappings become dotted names, as rcl reads them."""
    out = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _section_node(section: str) -> str | None:
    """Node a section addresses: 'biped_sim', '/biped_sim', '/**/biped_sim'; None: '/**'."""
    if section in ("/**", "**"):
        return None
    return section.split("/")[-1]


def check_run_file(path, overrides: dict | None = None,
                   compose: bool | None = None, controller: str | None = None) -> RunFile:
    """Check a parameter file for ``uvg-ros run``: known sections and keys, types and
    ranges, a known and available controller. ``overrides``: {node: {name: value}}
    applied on top (command-line options); ``compose`` (not None) replaces the file's
    ``compose``, ``controller`` (not None) its ``controller``. The mode manager runs the
    UVG law: it takes the ``uvg_controller`` section too, its own on top. Raises
    ParameterError (one line)."""
    path = Path(path).resolve()
    sections = read_params_file(path)
    shared: dict = {}
    per_node: dict = {node: {} for node in NODES}
    every_key = set(RUN_KEYS) | BUILTIN_KEYS
    for params in NODES.values():
        every_key |= {p.name for p in params}
    for section, values in sections.items():
        node = _section_node(section)
        if node is None:
            for key in values:
                if key not in every_key:
                    raise ParameterError(f"{path}: /**: '{key}' is not a parameter of any "
                                         "node of the run")
            shared.update(values)
            continue
        if node not in NODES:
            raise ParameterError(f"{path}: section '{section}' is not a node of the run "
                                 f"(nodes: {', '.join(NODES)})")
        known = spec(node)
        for key in values:
            if key not in known and key not in BUILTIN_KEYS:
                raise ParameterError(f"{path}: {node}: '{key}' is not a parameter of {node} "
                                     f"(known: {', '.join(sorted(known)) or 'none'})")
        per_node[node].update(values)
    controller = _controller(path, shared, controller)
    if compose is None:
        compose = RUN_KEYS["compose"].check(shared.get("compose", False), f"{path}: /**: ")
    sim_given = {**shared, **per_node["biped_sim"], **(overrides or {}).get("biped_sim", {})}
    profile = spec("biped_sim")["profile"].check(sim_given.get("profile", "simulation"),
                                                 f"{path}: biped_sim: ")
    if compose and profile == "hardware":
        raise ParameterError(f"{path}: compose runs biped_sim and the controller in one "
                             "process; the hardware profile needs the state_estimator "
                             "between them (compose: false)")
    run = RunFile(path, controller, {}, compose, profile == "hardware")
    for node in run.nodes:
        known = spec(node)
        given = _given(node, known, shared, per_node, overrides or {})
        values = {}
        for name, param in known.items():
            values[name] = param.check(given[name], f"{path}: {node}: ") if name in given \
                else param.default
        if "a_star_deg" in values and (node != "biped_sim" or not values["initial_q"]):
            check_a_star(values["a_star_deg"], f"{path}: {node}: ")
        run.values[node] = values
    return run


def _controller(path, shared: dict, controller: str | None) -> str:
    """The run's controller: ``controller`` if given, else the file's ``/**`` one."""
    if controller is None:
        controller = RUN_KEYS["controller"].check(shared.get("controller", "uvg"),
                                                  f"{path}: /**: ")
    if controller not in CONTROLLERS:
        raise ParameterError(f"{path}: /**: parameter 'controller': unknown controller "
                             f"{controller!r} (known: {', '.join(CONTROLLERS)})")
    return controller


def _given(node: str, known: dict, shared: dict, per_node: dict, overrides: dict) -> dict:
    """What the file and the overrides give ``node``: ``/**``, its section (the mode
    manager's after uvg_controller's, whose law it runs), the overrides."""
    given = {k: v for k, v in shared.items() if k in known}
    if node == CONTROLLERS[MODES_CONTROLLER]:
        given.update((k, v) for k, v in per_node["uvg_controller"].items() if k in known)
    given.update(per_node[node])
    given.update(overrides.get(node, {}))
    return given


def resolve_data_file(name: str, base: Path | None = None) -> Path:
    """Where a data file parameter (e.g. biped_file) points: absolute as given; relative
    to ``base`` (the parameter file's directory), the working directory, then the
    uvg_ros share config/ directory, first that exists. Raises ParameterError."""
    path = Path(name).expanduser()
    if path.is_absolute():
        if path.is_file():
            return path
        raise ParameterError(f"{path}: no such file")
    candidates = ([base / path] if base is not None else []) + [Path.cwd() / path]
    for candidate in candidates:
        if candidate.is_file():
            return candidate.resolve()
    share = _share_config()
    if share is not None:
        candidates.append(share / path)
        if (share / path).is_file():
            return (share / path).resolve()
    looked = ", ".join(str(c.parent) for c in candidates)
    raise ParameterError(f"{name}: no such file (looked in {looked})")


def _share_config() -> Path | None:
    """The uvg_ros share config/ directory from the ament index, or None. The index
    needs AMENT_PREFIX_PATH: a process sets it with ``rosenv.prepare_current_process``
    before looking files up (the nodes' ``process.run`` and ``uvg-ros run`` do)."""
    if get_package_share_directory is None:
        return None
    try:
        return Path(get_package_share_directory("uvg_ros")) / "config"
    except (PackageNotFoundError, KeyError, ValueError, OSError):
        return None


# --------------------------------------------------------------------------- documentation

#: Where docs/ros_graph.md's generated parameter section starts and ends.
DOC_BEGIN = "<!-- parameters: generated by python -m uvg_ros.ros.node_params -->"
DOC_END = "<!-- end of the generated parameters -->"


def _doc_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return "[" + ", ".join(_doc_value(v) for v in value) + "]"
    if isinstance(value, str):
        return f"`{value}`" if value else "''"
    return f"{value:g}" if isinstance(value, float) else str(value)


def _doc_allowed(param: Param) -> str:
    parts = []
    if param.range is not None:
        parts.append(f"[{param.range[0]:g}, {param.range[1]:g}]")
    if param.choices:
        parts.append(", ".join(param.choices))
    if param.lengths:
        parts.append(f"{' or '.join(map(str, param.lengths))} entries")
    return "; ".join(parts)


def markdown() -> str:
    """docs/ros_graph.md's parameter section: a table per node, from the tables above."""
    lines = [DOC_BEGIN]
    for node, params in (*NODES.items(), ("live_view", LIVE_VIEW)):
        lines += ["", f"**{node}**", "", "| parameter | type | default | allowed | what |",
                  "| --- | --- | --- | --- | --- |"]
        lines += [f"| `{p.name}` | {p.kind} | {_doc_value(p.default)} | {_doc_allowed(p)} | "
                  f"{p.description.replace('|', '/')} |" for p in params]
    return "\n".join([*lines, "", DOC_END])


if __name__ == "__main__":
    print(markdown())
