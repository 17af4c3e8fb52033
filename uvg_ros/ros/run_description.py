"""The nodes of one run of the stack, read from its parameter file (no rclpy, no launch).

The one source of a run for both ways of starting it: ``uvg-ros run``
(``uvg_ros.ros.launch.launcher``: each node a subprocess) and ``launch/uvg.launch.py``
(``ros2 launch`` on a full ROS 2 install). :func:`describe_run` checks the file
(``node_params.check_run_file``), resolves the data files it names and returns the
nodes in start order, each with its executable, the parameter file, the parameters set
on top of that file and the environment variables the run sets for it.

biped_sim starts last and waits until every other node subscribes to its topics
(``wait_for_subscribers``): the counts come from :data:`SUBSCRIBES`, so a recorder
told to record fewer topics, the launcher's own listener and the live view are all
counted, and the first state reaches everyone.

Layout: a process per node by default (as deployed). Composed (``compose: true`` in
the file's ``/**``, or ``uvg-ros run --compose``), biped_sim's process is
``nodes.control_loop``, which hosts the controller node too (:attr:`NodeLaunch.hosted`):
the nodes keep their names and parameters, so the waits and checks are the same.

``realtime_priority`` (SCHED_FIFO for the control loop) takes effect in realtime mode
only: biped_sim ignores it in lockstep, and the run sets the controller's to 0 there.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field, replace
from datetime import datetime
from pathlib import Path

from uvg_ros.control.uvg import UvgSettings
from uvg_ros.errors import ParameterError
from uvg_ros.ros import topics
from uvg_ros.ros.node_params import (
    COMMANDER,
    CONTROLLERS,
    ESTIMATOR,
    MODES_CONTROLLER,
    RunFile,
    check_run_file,
    resolve_data_file,
)
from uvg_ros.ros.node_settings import MODES, LiveViewSettings

#: Node name of the live view (``uvg-ros run --live``), see ``uvg_ros.ros.nodes.live_view``.
LIVE_VIEW = "live_view"
#: Where the live view listens: this machine only; the port ``uvg-ros run --live`` uses
#: (the live view's default).
LIVE_HOST, LIVE_PORT = "127.0.0.1", LiveViewSettings().port
#: Environment variable ``uvg-ros run`` sets for its nodes: its own process id (a node
#: dies with that process, ``nodes.process.die_with_launcher``).
LAUNCHER_PID = "UVG_ROS_LAUNCHER_PID"
#: Exit statuses of the nodes: done (or stopped by a signal), a bad parameter or file,
#: the run ended in a failure mode or a controller timeout (biped_sim).
NODE_EXIT_OK, NODE_EXIT_ERROR, NODE_EXIT_RUN_FAILED = 0, 1, 2
#: Node name of the launcher's listener (``uvg_ros.ros.nodes.run_listener``), not launched.
LISTENER = "uvg_ros_run"
#: The node whose exit ends the run.
ENDS_RUN = "biped_sim"
#: The executable of the composed control loop (biped_sim + the controller).
CONTROL_LOOP = "control_loop"
#: biped_sim's topics, in the order of its ``wait_for_subscribers`` entries.
SIM_TOPICS = tuple(t.name for t in (topics.BIPED_STATE, topics.BIPED_STATE_BATCH,
                                    topics.JOINT_STATES, topics.BASE_POSE, topics.BASE_TWIST,
                                    topics.GAIT_EVENTS, topics.SIM_STATUS, topics.CLOCK,
                                    topics.MARKERS, topics.TF, topics.ROBOT_DESCRIPTION))
#: biped_sim's topics in the hardware profile: the sensors instead of /biped_state (the
#: state_estimator publishes that).
HARDWARE_SIM_TOPICS = tuple(t.name for t in topics.SENSORS) + SIM_TOPICS[1:]
#: The state_estimator's topics, in the order of its ``wait_for_subscribers`` entries.
ESTIMATOR_TOPICS = (topics.BIPED_STATE.name,)
#: Niceness of the nodes off the control loop (COT monitor, recorder, live view). They
#: take every state too, and on a 2-core machine at 1 kHz the four processes want more
#: than the cores have at times; the kernel then runs the simulator and the controller
#: first, and the bookkeeping catches up from its deep queues (as a robot's logging runs
#: below its control loop's priority).
BOOKKEEPING_NICE = 10
OFF_THE_LOOP = ("cot_monitor", "recorder", LIVE_VIEW)
#: A controller's topics, in the order of its ``wait_for_subscribers`` entries.
CONTROLLER_TOPICS = (topics.EFFORT_COMMAND.name, topics.DIAGNOSTICS.name)
#: The mode manager's parameters the run sets on it: where it starts and UVG's settings.
MODE_MANAGER_SETS = ("a_star_deg", "start_speed", "initiation_plan", "stopping_plan",
                     *UvgSettings.__dataclass_fields__)
#: Topics each node subscribes to (the recorder's come from its ``topics`` parameter).
SUBSCRIBES = {
    ENDS_RUN: (topics.EFFORT_COMMAND.name,),
    "uvg_controller": (topics.BIPED_STATE.name,),
    "nmpc_controller": (topics.BIPED_STATE.name,),
    "mode_manager": (topics.BIPED_STATE.name, topics.WALK_COMMAND.name),
    COMMANDER: (topics.CLOCK.name,),
    "cot_monitor": (topics.BIPED_STATE_BATCH.name, topics.GAIT_EVENTS.name),
    ESTIMATOR: tuple(t.name for t in topics.SENSORS),
    LISTENER: (topics.SIM_STATUS.name, topics.COT_REPORT.name, topics.GAIT_EVENTS.name),
    LIVE_VIEW: (topics.MARKERS.name, topics.JOINT_STATES.name, topics.BASE_POSE.name,
                topics.COT_REPORT.name, topics.SIM_STATUS.name, topics.TF.name,
                topics.ROBOT_DESCRIPTION.name, topics.MODE_CHANGE.name),
}


@dataclass(frozen=True)
class NodeLaunch:
    """One node of the run (one process). ``overrides`` ({parameter: str, int, float, bool
    or list of str}) win over ``params_file``'s sections; ``env`` is set on top of the
    caller's; ``arguments`` come before ``--ros-args``; ``hosted``: further nodes in the
    same process (the composed control loop), each with its own overrides."""

    name: str
    executable: str      # console script (ros2 run uvg_ros <executable>), a module of nodes/
    params_file: Path
    overrides: dict = field(default_factory=dict)
    env: dict = field(default_factory=dict)
    arguments: tuple[str, ...] = ()
    hosted: tuple[NodeLaunch, ...] = ()
    nice: int = 0        # CPU niceness of the process (BOOKKEEPING_NICE: off the loop)

    @property
    def module(self) -> str:
        return f"uvg_ros.ros.nodes.{self.executable}"

    def argv(self, python: str = sys.executable) -> list[str]:
        """The node's command line: ``python -m <module> [arguments] --ros-args ...``."""
        return [python, "-m", self.module, *self.arguments, *self.ros_arguments()]

    def ros_arguments(self) -> list[str]:
        """``--ros-args --params-file F -p node:name:=value ...`` for this node and the
        nodes it hosts. ``-p node:name:=value`` addresses the node, so it wins over the
        file's sections (a bare ``-p name:=value`` counts as ``/**`` and loses to them).
        Values are written as JSON, which rcl reads as YAML of the same type."""
        cmd = ["--ros-args", "--params-file", str(self.params_file)]
        for node in (self, *self.hosted):
            for name, value in node.overrides.items():
                cmd += ["-p", f"{node.name}:{name}:={json.dumps(value)}"]
        return cmd


@dataclass(frozen=True)
class RunDescription:
    """A checked run: its parameter file, the biped design file, the bag, the nodes."""

    run_file: RunFile
    biped_file: Path
    bag: Path
    nodes: tuple[NodeLaunch, ...]

    def in_domain(self, domain_id: int) -> RunDescription:
        """The same run with ROS_DOMAIN_ID ``domain_id`` set for every node."""
        return replace(self, nodes=tuple(
            replace(n, env={**n.env, "ROS_DOMAIN_ID": str(int(domain_id))})
            for n in self.nodes))

    def node(self, name: str) -> NodeLaunch:
        """The node ``name``, whether it has a process of its own or is hosted."""
        return next(n for n in self.all_nodes if n.name == name)

    @property
    def all_nodes(self) -> list[NodeLaunch]:
        return [m for n in self.nodes for m in (n, *n.hosted)]

    @property
    def composed(self) -> bool:
        return any(n.hosted for n in self.nodes)

    @property
    def names(self) -> list[str]:
        return [n.name for n in self.nodes]

    @property
    def live_port(self) -> int | None:
        """The live view's port, None without one."""
        live = [n for n in self.nodes if n.name == LIVE_VIEW]
        return live[0].overrides["port"] if live else None


def default_params_file() -> Path:
    """config/uvg.yaml: in the working directory, else in the uvg_ros share directory."""
    return resolve_data_file("uvg.yaml", base=Path("config"))


def _node_sets(name: str, run_file: RunFile, biped_file: Path, bag_path: Path,
               live_port: int | None) -> dict:
    """The parameters ``uvg-ros run`` sets on node ``name`` over the file (the
    ``wait_for_subscribers`` entries and the controller's priority apart)."""
    sets: dict = {}
    if "biped_file" in run_file.values.get(name, {}):
        sets["biped_file"] = str(biped_file)
    if name == ENDS_RUN:
        sets.update(steps=run_file.values[name]["steps"], mode=run_file.values[name]["mode"])
        if run_file.controller == MODES_CONTROLLER:  # at the first speed's a*, or standing
            sets.update({k: run_file.values[name][k]
                         for k in ("a_star_deg", "initiation_plan", "stopping_plan",
                                   "max_time")})
    elif name == CONTROLLERS[MODES_CONTROLLER]:
        # its start and the UVG settings it takes from the uvg_controller section, which
        # the node itself does not read
        sets.update({k: run_file.values[name][k] for k in MODE_MANAGER_SETS})
    elif name == COMMANDER:
        sets["command"] = run_file.values[name]["command"]
    elif name == "recorder":
        sets["bag_path"] = str(bag_path)
    elif name == "nmpc_controller":
        sets["trajectory_file"] = str(_data_file(run_file, name, "trajectory_file",
                                                 f"{name}: "))
    elif name == LIVE_VIEW:
        sets["port"] = int(live_port)  # type: ignore[arg-type]
    return sets


def _composed(nodes: list, controller_label: str) -> list:
    """``nodes`` with biped_sim and the controller as one control_loop process."""
    controller = next(n for n in nodes if n.name in CONTROLLERS.values())
    sim = next(n for n in nodes if n.name == ENDS_RUN)
    loop = replace(sim, executable=CONTROL_LOOP, arguments=("--controller", controller_label),
                   hosted=(replace(controller, env={}),))
    return [loop if n is sim else n for n in nodes if n is not controller]


def _commanded_overrides(command, start, rest, steps) -> dict:
    """The parameters a run with speed commands sets (``describe_run``'s ``command``,
    ``start``, ``rest``), by node."""
    manager = CONTROLLERS[MODES_CONTROLLER]
    overrides: dict = {"biped_sim": {}, "recorder": {}, COMMANDER: {}, manager: {}}
    if command is not None:
        overrides[COMMANDER]["command"] = command
    if start is not None:
        a_star_deg, speed = start
        overrides["biped_sim"]["a_star_deg"] = a_star_deg
        overrides[manager].update(a_star_deg=a_star_deg, start_speed=speed)
    if rest is not None:
        initiation, stopping, max_time = rest
        overrides["biped_sim"].update(initiation_plan=str(initiation),
                                      stopping_plan=str(stopping), steps=steps or 0)
        if max_time:
            overrides["biped_sim"]["max_time"] = max_time
        overrides[manager].update(initiation_plan=str(initiation), stopping_plan=str(stopping))
    return overrides


def describe_run(params, *, steps: int | None = None, bag=None, live_port: int | None = None,
                 launcher_listens: bool = False, domain_id: int | None = None,
                 now: datetime | None = None, mode: str | None = None,
                 compose: bool | None = None, command: str | None = None,
                 start: tuple[float, float] | None = None,
                 rest: tuple[Path, Path, float] | None = None) -> RunDescription:
    """The run of parameter file ``params`` (ParameterError if it is wrong).

    ``steps``, ``mode`` and ``bag`` replace the file's biped_sim.steps, biped_sim.mode
    and recorder.bag_path (default bag: the directory ``bags/<file stem>-<now>-<pid>``); ``compose``
    (not None) the file's ``compose``; ``live_port`` adds the live view serving on
    127.0.0.1:<port>; ``launcher_listens``: ``uvg-ros run``'s listener is one more
    subscriber biped_sim waits for; ``domain_id`` sets ROS_DOMAIN_ID. ``command`` (a
    schedule, ``control.modes.parse_schedule``) makes the run's controller the mode
    manager, with the walk_commander playing it; ``start`` = (a* deg, speed m/s) where
    such a run starts walking (``launch.commands.plan_start``); ``rest`` = (initiation
    plan, stopping plan, max sim time or 0 for the file's) a run from rest
    (``launch.commands.plan_rest``): biped_sim stands at the initiation plan's rest
    posture, with no step limit unless ``steps`` gives one."""
    overrides = _commanded_overrides(command, start, rest, steps)
    if steps is not None:
        overrides["biped_sim"]["steps"] = steps
    if mode is not None:
        if mode not in MODES:
            raise ParameterError(f"mode {mode!r} is not one of {', '.join(MODES)}")
        overrides["biped_sim"]["mode"] = mode
    if bag:
        overrides["recorder"]["bag_path"] = str(bag)
    run_file = check_run_file(params, overrides, compose,
                              MODES_CONTROLLER if command is not None else None)
    biped_file = _data_file(run_file, "biped_sim", "biped_file", "")
    # The process id too: two runs started in the same second would share one bag
    # directory and one log directory.
    bag_path = run_file.values["recorder"]["bag_path"] or \
        f"bags/{run_file.path.stem}-{(now or datetime.now()):%Y%m%d-%H%M%S}-{os.getpid()}"
    bag_path = Path(bag_path).expanduser().resolve()

    names = list(run_file.nodes)
    if live_port is not None:
        names.insert(names.index(ENDS_RUN), LIVE_VIEW)
    listeners = [n for n in names if n != ENDS_RUN] + ([LISTENER] if launcher_listens else [])
    recorded = tuple(entry.partition(":")[0] for entry in run_file.values["recorder"]["topics"])

    def wait_for(own_topics, listening):
        counts = {t: sum(t in (recorded if n == "recorder" else SUBSCRIBES.get(n, ()))
                         for n in listening) for t in own_topics}
        return [f"{t}={n}" for t, n in counts.items() if n > 0]

    env = {} if domain_id is None else {"ROS_DOMAIN_ID": str(int(domain_id))}
    nodes = []
    for name in names:
        sets = _node_sets(name, run_file, biped_file, bag_path, live_port)
        if name == ENDS_RUN:
            sets["wait_for_subscribers"] = wait_for(
                HARDWARE_SIM_TOPICS if run_file.hardware else SIM_TOPICS, listeners)
        if name == ESTIMATOR:
            sets["wait_for_subscribers"] = wait_for(
                ESTIMATOR_TOPICS, [n for n in names if n != name])
        if name in CONTROLLERS.values():
            sets["wait_for_subscribers"] = wait_for(
                CONTROLLER_TOPICS, [n for n in names if n != name])
            if run_file.values[ENDS_RUN]["mode"] == "lockstep":
                sets["realtime_priority"] = 0  # as biped_sim's: realtime mode only
        nodes.append(NodeLaunch(name, name, run_file.path, sets, dict(env),
                                nice=BOOKKEEPING_NICE if name in OFF_THE_LOOP else 0))
    if run_file.compose:
        nodes = _composed(nodes, run_file.controller)
    return RunDescription(run_file, biped_file, bag_path, tuple(nodes))


def _data_file(run_file: RunFile, node: str, param: str, where: str) -> Path:
    """A data file parameter, found next to the run file first (``resolve_data_file``)."""
    try:
        return resolve_data_file(run_file.values[node][param], base=run_file.path.parent)
    except ParameterError as err:
        raise ParameterError(f"{run_file.path}: {where}parameter '{param}': {err}") from None
