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
from uvg_ros.model.names import MOTOR_NAMES
from uvg_ros.ros import topics
from uvg_ros.settings import described

try:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
except ImportError:  # no ROS 2 here: files are looked up in the working directory only
    PackageNotFoundError, get_package_share_directory = LookupError, None

KINDS = ("bool", "int", "double", "string", "double_array", "string_array")
#: biped_sim's modes (``uvg-ros run --mode``).
MODES = ("lockstep", "realtime")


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

#: Executors a node can spin on (``nodes.process.make_executor``).
EXECUTORS = ("events", "single_threaded")
DEFAULT_EXECUTOR = "events"
EXECUTOR = Param("executor", "string", DEFAULT_EXECUTOR,
                 "rclpy executor of the node's process: events (EventsExecutor, dispatch in "
                 "C++) or single_threaded (SingleThreadedExecutor)", choices=EXECUTORS)

#: SCHED_FIFO for the control loop's processes (``nodes.scheduling.apply_realtime_priority``).
REALTIME_PRIORITY = Param(
    "realtime_priority", "int", 0, "SCHED_FIFO priority (1-99) of every thread of this "
    "node's process (Linux; it needs CAP_SYS_NICE or an rtprio limit, else a warning and "
    "the normal scheduler); 0 = the normal scheduler. biped_sim applies it in realtime "
    "mode only, and uvg-ros run sets the controller's to 0 in lockstep (no deadline "
    "there, and a loop busy above everything else would starve the recorder of a small "
    "machine)", range=(0, 99))

#: Short scheduler slices for the control loop's threads (``nodes.scheduling.apply_sched_slice``).
SCHED_SLICE = Param(
    "sched_slice_us", "int", 100, "slice (us) asked of Linux's normal scheduler (EEVDF, "
    "Linux 6.12+: sched_setattr's sched_runtime) for every thread of this node's process "
    "when it runs without SCHED_FIFO; a thread with a shorter slice takes the core sooner "
    "from one with a longer one. On two shared cores the controller was often woken on "
    "the core where the simulator still published its bookkeeping and waited for it to "
    "end. The kernel clamps it to 100-100000; 0 = the kernel's default", range=(0, 100_000))

BIPED_FILE = Param("biped_file", "string", "biped.yaml",
                   "biped design YAML (uvg_ros.model.params); a relative path is looked up in "
                   "the working directory, then in the uvg_ros share config/ directory")
A_STAR = Param("a_star_deg", "double", -0.7,
               "virtual slope a* of the passive gait replicated (deg; downhill < 0)",
               range=(-10.0, 10.0))

BIPED_SIM = (
    BIPED_FILE,
    A_STAR,
    EXECUTOR,
    REALTIME_PRIORITY,
    SCHED_SLICE,
    Param("slope_deg", "double", 0.0, "ground slope the biped walks on (deg; downhill < 0)",
          range=(-10.0, 10.0)),
    Param("mode", "string", "lockstep",
          "lockstep: step only when the command for the current state arrives; realtime: "
          "advance one control period per tick of the wall clock, holding the newest "
          "command", choices=MODES),
    Param("integrator", "string", "auto", "simulator integrator: compiled (one generated C "
          "call per control period), scipy (the reference DOP853 loop), auto (compiled "
          "when this uvg_ros has it)", choices=("auto", "compiled", "scipy")),
    Param("control_period", "double", 0.001, "control period: zero-order hold of each "
          "command (s)", range=(1e-4, 0.1)),
    Param("steps", "int", 10, "heelstrikes to simulate; 0 = until a failure or max_time",
          range=(0, 1_000_000)),
    Param("max_time", "double", 0.0, "simulated time limit (s); 0 = none", range=(0.0, 1e6)),
    Param("torque_limits", "double_array", [100.0, 100.0, 100.0, 100.0],
          f"per-motor torque limit |tau| <= limit, N m, order {', '.join(MOTOR_NAMES)}; "
          "larger commands are clamped (and counted)", range=(0.0, 1e6),
          lengths=(4,)),
    Param("initial_q", "double_array", [], "initial coordinates q (empty: the gait's state "
          "from uvg_ros.gait.walk.initial_state)", range=(-1e3, 1e3), lengths=(0, 6, 7)),
    Param("initial_dq", "double_array", [], "initial rates dq (with initial_q)",
          range=(-1e3, 1e3), lengths=(0, 6, 7)),
    Param("initial_stance", "int", 1, "stance leg of the initial state (with initial_q)",
          range=(1, 2)),
    Param("startup_timeout", "double", 60.0, "wall time (s) to wait for subscribers and "
          "the first command before giving up", range=(0.1, 3600.0)),
    Param("command_timeout", "double", 2.0, "wall time (s) without a valid command after "
          "which the run ends with status controller_timeout", range=(0.01, 3600.0)),
    Param("resend_period", "double", 0.1, "wall time (s) between re-sends of the current "
          "state until the first command arrives", range=(0.01, 60.0)),
    Param("wait_for_subscribers", "string_array", [], "before the first state, wait until "
          "each listed topic has that many subscribers: entries '/topic=N', e.g. "
          "'/biped_state=3'; empty: start at once"),
    Param("marker_period", "double", 0.04, "simulated time (s) between stick-figure "
          "markers (one falling on a state with views waits a period); 0 = none",
          range=(0.0, 60.0)),
    Param("clock_period", "double", 0.0, "lockstep: simulated time (s) between /clock "
          "messages; 0 = with every state (realtime publishes none: the wall clock is the "
          "run's clock)", range=(0.0, 60.0)),
    Param("views_period", "double", 0.02, "simulated time (s) between the standard views "
          "of the state (/joint_states, /base_pose, /base_twist); 0 = with every state "
          "(/biped_state, the controllers' message, always comes with every state)",
          range=(0.0, 60.0)),
    Param("state_batch", "int", 20, "states per /biped_state_batch message (the "
          "bookkeeping's copy of every state: COT monitor, recorder); 1 = one message per "
          "state; the last batch of a run may be shorter", range=(1, 10_000)),
    Param("status_period", "double", 0.5, "wall time (s) between SimStatus messages",
          range=(0.01, 3600.0)),
)

#: A controller subscribes to /biped_state only once its own publishers have these
#: subscribers, so whoever records its commands hears the first one (uvg-ros run sets it).
CONTROLLER_WAIT_FOR = Param(
    "wait_for_subscribers", "string_array", [], "before subscribing to /biped_state, "
    "wait until each listed topic of this node has that many subscribers: entries "
    "'/topic=N', e.g. '/effort_command=2'; empty: subscribe at once")


def settings_params(cls) -> tuple[Param, ...]:
    """One Param per described field of the settings dataclass ``cls``
    (``uvg_ros.settings.setting``): name, default, description, range, choices and
    lengths from the field; the kind from the default's type."""
    out = []
    for f in described(cls):
        meta = f.metadata
        default = list(f.default) if isinstance(f.default, tuple) else f.default
        out.append(Param(f.name, _kind(f.name, default), default, meta["description"],
                         range=meta["range"], choices=meta["choices"],
                         lengths=meta["lengths"]))
    return tuple(out)


def _kind(name: str, default) -> str:
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "int"
    if isinstance(default, float):
        return "double"
    if isinstance(default, str):
        return "string"
    if isinstance(default, list) and default and all(isinstance(v, float) for v in default):
        return "double_array"
    if isinstance(default, list) and default and all(isinstance(v, str) for v in default):
        return "string_array"
    raise TypeError(f"setting {name!r}: no ROS 2 parameter type for default {default!r}")


#: The UVG node: its files, a*, then UvgSettings' fields (the torso damping).
UVG_CONTROLLER = (
    BIPED_FILE,
    A_STAR,
    EXECUTOR,
    REALTIME_PRIORITY,
    SCHED_SLICE,
    CONTROLLER_WAIT_FOR,
    Param("diagnostics_every", "int", 1, "publish ControllerDiagnostics every N updates; "
          "0 = never", range=(0, 1_000_000)),
    *settings_params(UvgSettings),
)


#: NMPC tracking a TOPT trajectory: the node's files, then NmpcSettings' fields.
NMPC_CONTROLLER = (
    BIPED_FILE,
    EXECUTOR,
    REALTIME_PRIORITY,
    SCHED_SLICE,
    Param("trajectory_file", "string", "topt_v0.30.json",
          "TOPT trajectory file (uvg-ros topt) to track; must have been solved for the "
          "biped_file's parameters. Relative paths as biped_file"),
    *settings_params(NmpcSettings),
    CONTROLLER_WAIT_FOR,
    Param("diagnostics_every", "int", 1, "publish ControllerDiagnostics every N solves; "
          "0 = never", range=(0, 1_000_000)),
)

COT_MONITOR = (BIPED_FILE, EXECUTOR)

RECORDER = (
    EXECUTOR,
    Param("biped_file", "string", "", "biped design to store in the recording (metadata "
          "uvg_ros_biped) so it can be analysed offline; empty: none"),
    Param("bag_path", "string", "", "where to record: a bag directory (metadata.yaml and "
          "split .mcap files, as rosbag2 writes it), or one MCAP file when the name ends in "
          ".mcap; empty: the directory bags/run-<time> in the working directory"),
    Param("topics", "string_array", [t.name for t in topics.ALL if t.recorded],
          "topics to record: '/name' (a topic of the stack) or '/name:pkg/msg/Type'"),
    Param("compression", "string", "zstd", "chunk compression",
          choices=("none", "lz4", "zstd")),
    Param("chunk_size", "int", 262144, "MCAP chunk size (bytes, uncompressed); a chunk "
          "also ends at every flush (0.25 s)", range=(1024, 1 << 30)),
    Param("split_duration", "double", 5.0, "bag directory: a split file ends when its "
          "messages span this many seconds of receive time (0: no limit); a killed "
          "recorder loses at most the open split (uvg-ros bag recover saves its flushed "
          "chunks)", range=(0.0, 86400.0)),
    Param("split_size", "int", 0, "bag directory: a split file also ends at this many "
          "bytes of message data (0: no limit)", range=(0, 1 << 40)),
    Param("qos_depth", "int", 1000, "keep-last depth of each recording subscription",
          range=(1, 1_000_000)),
)

#: Controller name -> node name.
CONTROLLERS = {"uvg": "uvg_controller", "nmpc": "nmpc_controller"}

#: Node name -> its parameters.
NODES = {"biped_sim": BIPED_SIM, "uvg_controller": UVG_CONTROLLER,
         "nmpc_controller": NMPC_CONTROLLER,
         "cot_monitor": COT_MONITOR, "recorder": RECORDER}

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

    @property
    def nodes(self) -> list[str]:
        return ["recorder", "cot_monitor", CONTROLLERS[self.controller], "biped_sim"]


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
                   compose: bool | None = None) -> RunFile:
    """Check a parameter file for ``uvg-ros run``: known sections and keys, types and
    ranges, a known and available controller. ``overrides``: {node: {name: value}}
    applied on top (command-line options); ``compose`` (not None) replaces the file's
    ``compose``. Raises ParameterError (one line)."""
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
    controller = RUN_KEYS["controller"].check(shared.get("controller", "uvg"), f"{path}: /**: ")
    if controller not in CONTROLLERS:
        raise ParameterError(f"{path}: /**: parameter 'controller': unknown controller "
                             f"{controller!r} (known: {', '.join(CONTROLLERS)})")
    if compose is None:
        compose = RUN_KEYS["compose"].check(shared.get("compose", False), f"{path}: /**: ")
    run = RunFile(path, controller, {}, compose)
    for node in run.nodes:
        known = spec(node)
        given = {k: v for k, v in shared.items() if k in known}
        given.update(per_node[node])
        given.update((overrides or {}).get(node, {}))
        values = {}
        for name, param in known.items():
            values[name] = param.check(given[name], f"{path}: {node}: ") if name in given \
                else param.default
        run.values[node] = values
    return run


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
