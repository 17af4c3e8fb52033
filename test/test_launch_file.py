"""launch/uvg.launch.py starts the run ``uvg-ros run`` starts, from the same description.

launch and launch_ros have no wheels, so the file runs here against stand-ins that
record what it asks for (``DeclareLaunchArgument``, ``OpaqueFunction``, ``Node``, ...);
the nodes it would launch must be ``run_description.describe_run``'s, and equal to the
launcher's but for the one difference the launcher adds: its own listener is one more
subscriber biped_sim waits for, on the topics it listens to.
"""

from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
import types
from argparse import Namespace
from pathlib import Path

import pytest
import yaml

from uvg_ros.ros.launch import launcher, prestart
from uvg_ros.ros.node_params import NODES
from uvg_ros.ros.run_description import LISTENER, SUBSCRIBES, describe_run

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILE = REPO / "launch" / "uvg.launch.py"


class Recorded:
    """A stand-in for a launch action: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.launch_configurations.get(self.name, "")


@pytest.fixture
def launch_file(monkeypatch):
    """The launch file's module, imported against stand-in launch packages."""
    fakes = {
        "launch": {"LaunchDescription": Recorded},
        "launch.actions": {name: type(name, (Recorded,), {}) for name in
                           ("DeclareLaunchArgument", "OpaqueFunction", "Shutdown")},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": type("Node", (Recorded,), {})},
    }
    for name, attrs in fakes.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)
    namespace: dict = {"__name__": "uvg_launch"}
    exec(compile(LAUNCH_FILE.read_text(), str(LAUNCH_FILE), "exec"), namespace)
    return namespace


def launched(namespace, **arguments) -> list:
    """The Node actions the launch file returns for ``arguments`` (launch arguments)."""
    description = namespace["generate_launch_description"]()
    (actions,) = description.args
    declared = [a.args[0] for a in actions if type(a).__name__ == "DeclareLaunchArgument"]
    assert set(arguments) <= set(declared)
    (opaque,) = [a for a in actions if type(a).__name__ == "OpaqueFunction"]
    context = types.SimpleNamespace(launch_configurations=arguments)
    return opaque.kwargs["function"](context)


def as_launched(node) -> dict:
    """A described node in the launch file's terms."""
    return {"package": "uvg_ros", "executable": node.executable, "name": node.name,
            "parameters": [str(node.params_file), node.overrides],
            "additional_env": node.env,
            "prefix": f"nice -n {node.nice}" if node.nice else None}


def test_the_launch_file_parses_and_takes_its_nodes_from_the_description_only():
    tree = ast.parse(LAUNCH_FILE.read_text(), filename=str(LAUNCH_FILE))
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert imported == {"launch", "launch.actions", "launch.substitutions",
                        "launch_ros.actions", "uvg_ros.ros.run_description"}
    calls = [n.func.id for n in ast.walk(tree)
             if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)]
    assert calls.count("describe_run") == 1 and calls.count("Node") == 1
    # No node, executable or parameter named here: they all come from the description.
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
               and isinstance(n.value, str)}
    named = set(NODES) | set(SUBSCRIBES) | {p.name for ps in NODES.values() for p in ps}
    arguments = {"params", "steps", "bag"}  # launch arguments, handed to describe_run
    assert not (strings - arguments) & named, (strings - arguments) & named


@pytest.mark.parametrize("config", ["uvg.yaml", "nmpc.yaml"])
def test_the_launch_file_starts_the_launchers_nodes(launch_file, config, tmp_path):
    params, bag = REPO / "config" / config, tmp_path / "run.mcap"
    nodes = launched(launch_file, params=str(params), steps="4", bag=str(bag))
    got = [dict(n.kwargs) for n in nodes]
    ends = [g.pop("on_exit") for g in got]
    for g in got:
        assert g.pop("output") == "screen"
    expected = describe_run(params, steps=4, bag=bag)
    assert got == [as_launched(n) for n in expected.nodes]
    # The run ends with biped_sim, and only with it.
    assert [type(e).__name__ if e is not None else None for e in ends] == \
        [None] * (len(nodes) - 1) + ["Shutdown"]
    assert got[-1]["name"] == "biped_sim"

    ours = launcher.describe(Namespace(params=str(params), steps=4, bag=str(bag), live=None))
    assert ours.names == [g["name"] for g in got]
    for theirs, mine in zip(got, ours.nodes, strict=True):
        mine_launched = as_launched(mine)
        if mine.name != "biped_sim":
            assert theirs == mine_launched
            continue
        wait_launch = theirs["parameters"][1].pop("wait_for_subscribers")
        wait_ours = mine_launched["parameters"][1].pop("wait_for_subscribers")
        assert theirs == mine_launched
        counts_launch = dict(e.split("=") for e in wait_launch)
        counts_ours = dict(e.split("=") for e in wait_ours)
        assert counts_ours == {t: str(int(n) + (t in SUBSCRIBES[LISTENER]))
                               for t, n in counts_launch.items()}
        # Without the listener: the controller alone on /biped_state, cot_monitor and the
        # recorder on its batches; the recorder alone on the standard views.
        assert counts_launch["/biped_state"] == "1" and counts_launch["/sim_status"] == "1"
        assert counts_launch["/biped_state_batch"] == "2"
        assert counts_launch["/joint_states"] == counts_launch["/base_pose"] == "1"


def test_the_launch_file_defaults_to_config_uvg_yaml(launch_file, tmp_path):
    nodes = launched(launch_file, bag=str(tmp_path / "b.mcap"))
    assert {n.kwargs["parameters"][0] for n in nodes} == {str(REPO / "config" / "uvg.yaml")}


def test_the_description_and_the_launcher_import_without_rclpy():
    """The launch file may load on a machine where only its caller has ROS set up, and
    uvg-ros's other commands start no ROS: neither module loads rclpy."""
    probe = ("import sys, uvg_ros.ros.run_description, uvg_ros.ros.launch.launcher; "
             "print(sorted(m for m in sys.modules if m.split('.')[0] in "
             "('rclpy', 'uvg_ros_msgs', 'foxglove')))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=120, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


@pytest.mark.parametrize(("config", "controller"), [("uvg.yaml", "uvg_controller"),
                                                    ("nmpc.yaml", "nmpc_controller")])
def test_the_controller_waits_for_whoever_hears_its_commands(config, controller, tmp_path):
    """biped_sim (and the recorder, when it records the commands) must hear the first
    command: the controller subscribes to /biped_state only when they listen, so
    biped_sim's own wait covers that. By default the recorder has the commands as
    applied in /biped_state_batch, not /effort_command; listed in its ``topics``, the
    controller waits for it too."""
    run = describe_run(REPO / "config" / config, bag=tmp_path / "b.mcap")
    node = {n.name: n for n in run.nodes}[controller]
    recorded = {e.partition(":")[0] for e in run.run_file.values["recorder"]["topics"]}
    assert "/effort_command" not in recorded and "/controller_diagnostics" in recorded
    assert node.overrides["wait_for_subscribers"] == ["/effort_command=1",
                                                      "/controller_diagnostics=1"]
    data = yaml.safe_load((REPO / "config" / config).read_text())
    data["recorder"]["ros__parameters"]["topics"] = [*sorted(recorded), "/effort_command"]
    for section in data.values():  # the data files, relative to config/
        params = section.get("ros__parameters") or {}
        for key in ("biped_file", "trajectory_file"):
            if isinstance(params.get(key), str):
                params[key] = str(REPO / "config" / params[key])
    (tmp_path / config).write_text(yaml.safe_dump(data))
    run = describe_run(tmp_path / config, bag=tmp_path / "b.mcap")
    node = {n.name: n for n in run.nodes}[controller]
    assert node.overrides["wait_for_subscribers"] == ["/effort_command=2",
                                                      "/controller_diagnostics=1"]


@pytest.mark.parametrize("compose", [False, True])
def test_the_bookkeeping_runs_below_the_control_loop(tmp_path, compose):
    """The COT monitor and the recorder start niced (BOOKKEEPING_NICE), the simulator and
    the controller (or the composed loop) at the caller's priority: the launcher's
    processes really get it (each probe prints its own niceness)."""
    from dataclasses import fields

    from uvg_ros.ros.run_description import BOOKKEEPING_NICE, NodeLaunch

    run = describe_run(REPO / "config" / "uvg.yaml", bag=tmp_path / "b.mcap", compose=compose)
    loop = {"biped_sim": 0} if compose else {"uvg_controller": 0, "biped_sim": 0}
    assert BOOKKEEPING_NICE > 0
    assert {n.name: n.nice for n in run.nodes} == {
        "cot_monitor": BOOKKEEPING_NICE, "recorder": BOOKKEEPING_NICE, **loop}

    class Probe(NodeLaunch):
        def argv(self, python=sys.executable):
            return [python, "-c", "import os; print(os.nice(0))"]

    start = launcher.Launch(run, domain=0, timeout=10.0)
    start.logs.mkdir(parents=True)
    base = os.nice(0)
    for node in run.nodes:
        start.start(Probe(**{f.name: getattr(node, f.name) for f in fields(node)}), {})
    niceness = {}
    for name, proc in start.procs.items():
        assert proc.wait(timeout=60) == 0
        niceness[name] = int((start.logs / f"{name}.log").read_text())
    assert niceness == {name: min(19, base + nice) for name, nice in
                        {n.name: n.nice for n in run.nodes}.items()}


def test_a_run_never_writes_over_an_earlier_runs_bag_or_logs(tmp_path, capsys):
    """`uvg-ros run --bag B` is refused before any node starts when B holds a recording
    or B.logs a run's logs (the node logs would be reopened and lost, the recording
    refused by the recorder only after the others had started); the race of two runs
    given one B at once is settled by claim_logs."""
    from uvg_ros.cli.main import main
    from uvg_ros.errors import UvgError

    params = REPO / "config" / "uvg.yaml"

    def refusal(bag):
        with pytest.raises(UvgError) as err:
            launcher.describe(Namespace(params=str(params), steps=1, bag=str(bag), live=None))
        return str(err.value)

    single = tmp_path / "run.mcap"
    single.write_bytes(b"an earlier run")
    assert refusal(single) == f"{single}: holds a recording already; give another --bag"
    (tmp_path / "dir").mkdir()
    (tmp_path / "dir" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    assert refusal(tmp_path / "dir") == \
        f"{tmp_path / 'dir'}: holds a bag already; give another --bag"
    logs = tmp_path / "lost.logs"
    logs.mkdir()
    (logs / "biped_sim.log").write_text("an earlier run's log\n")
    assert refusal(tmp_path / "lost") == \
        f"{logs}: holds an earlier run's logs; give another --bag"
    assert (logs / "biped_sim.log").read_text() == "an earlier run's log\n"
    # On the command line: one line, exit 2, the file as it was.
    assert main(["run", "--params", str(params), "--bag", str(single)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err == \
        f"uvg-ros: error: {single}: holds a recording already; give another --bag\n"
    assert single.read_bytes() == b"an earlier run"
    # An empty log directory is free; the first claim takes it, a second is refused.
    fresh = tmp_path / "fresh.logs"
    fresh.mkdir()
    launcher.describe(Namespace(params=str(params), steps=1, bag=str(tmp_path / "fresh"),
                                live=None))
    prestart.claim_logs(fresh)
    assert (fresh / prestart.CLAIM_FILE).read_text() == f"{os.getpid()}\n"
    with pytest.raises(UvgError) as err:
        prestart.claim_logs(fresh)
    assert str(err.value) == f"{fresh}: holds another run's logs; give another --bag"


def test_a_node_interrupted_while_it_imports_is_no_problem_of_the_run(tmp_path):
    """SIGINT from the launcher while a node still starts (the interpreter or its imports:
    numpy's C import turns the interrupt into an ImportError) ends it with code 1 before
    it ever shows on the ROS graph: that is the stop, not a failure. Seen on the graph, or
    without the launcher's SIGINT, or with another code, it is a failure; killed by the
    SIGINT itself it is the stop. Decided from exit codes and the graph, not from logs."""
    run = describe_run(REPO / "config" / "uvg.yaml", bag=tmp_path / "b.mcap")
    launch = launcher.Launch(run, domain=0, timeout=10.0)
    cases = [(1, True, False, True), (1, False, False, False), (2, True, False, False),
             (1, True, True, False), (-signal.SIGINT, True, True, True),
             (-signal.SIGINT, False, True, False)]
    for code, signalled, seen, expected in cases:
        launch.signalled = {"biped_sim"} if signalled else set()
        launch.seen_nodes = {"biped_sim"} if seen else {"recorder"}
        assert launch.interrupted_starting("biped_sim", code) is expected, \
            (code, signalled, seen)


def test_every_executable_a_run_starts_has_a_console_script():
    """ros2 launch starts each node by its console script (``ros2 run uvg_ros <node>``):
    every executable of a run, with --live and --compose too, is one of setup.py's, and
    setup.sh installed it."""
    tree = ast.parse((REPO / "setup.py").read_text())
    scripts = next(ast.literal_eval(node.value) for node in ast.walk(tree)
                   if isinstance(node, ast.Assign)
                   and any(getattr(t, "id", "") == "NODES" for t in node.targets))
    uvg = REPO / "config" / "uvg.yaml"
    executables = {n.executable for compose in (False, True)
                   for n in describe_run(uvg, live_port=8765, compose=compose).nodes}
    executables |= {n.executable for n in describe_run(REPO / "config" / "nmpc.yaml").nodes}
    assert "live_view" in executables
    assert executables <= set(scripts), executables - set(scripts)
    for script in executables:
        assert (Path(sys.executable).parent / script).is_file(), script
