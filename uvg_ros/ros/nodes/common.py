"""What every node shares: QoS from the topic map, declared parameters, and ``run``,
the start-up and shutdown sequence behind each node's ``main``.

Shutdown: SIGINT and SIGTERM set a stop flag (Python handlers; rclpy is initialised
with ``SignalHandlerOptions.NO``), the spin loop returns, and the node's ``close``
runs with the context still alive, so the simulator can publish its final status and
the recorder can take what is still queued and finalise its file. rclpy's own
handlers would shut the context down first. ``ExternalShutdownException`` (the
context shut down by someone else) ends the loop the same way.

Started by ``uvg-ros run`` (``LAUNCHER_PID`` in the environment), a node asks the kernel
for SIGTERM when the launcher ends (``prctl(PR_SET_PDEATHSIG)``, Linux), so it stops,
cleanly, even when the launcher is killed with SIGKILL and can stop nobody itself.

Executor: rclpy's EventsExecutor by default (parameter ``executor``, see
``node_params.EXECUTOR``): its waiting and dispatch are C++, where the
SingleThreadedExecutor rebuilds a wait set in Python for every callback; the latter
stays selectable for comparison (``benchmarks/bench_graph.py``). ``run`` can host several
nodes on one executor in one process (the composed control loop,
``nodes.control_loop``).

Scheduling: a node may ask for SCHED_FIFO (``realtime_priority``; biped_sim in realtime
mode, the controllers): ``run`` applies the highest asked of its nodes to every thread of
the process once they are built (:func:`apply_realtime_priority`), or logs one warning
where the system refuses it.

Realtime pacing (:class:`TickSchedule`): ticks on the steady clock at ``T0 + k P``, so
they do not drift; a tick's lateness is its jitter, a period with no tick of its own
(the process was busy for longer than a period) an overrun.

Errors a user can fix (``UvgError``: a bad parameter, a missing file) print one line,
``<node>: <message>``, and exit with status 1; anything else is a bug and keeps its
traceback.
"""

from __future__ import annotations

import ctypes
import errno
import math
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.task import Future
from uvg_ros_msgs.msg import BipedState, EffortCommand

from uvg_ros.errors import ParameterError, UvgError
from uvg_ros.model.finite import all_finite
from uvg_ros.model.names import MOTOR_NAMES, coordinate_names
from uvg_ros.ros import rosenv
from uvg_ros.ros.fixed_layout import FixedLayout, LayoutError
from uvg_ros.ros.node_params import (
    DEFAULT_EXECUTOR,
    NODES,
    Param,
    read_params_file,
    resolve_data_file,
    spec,
)
from uvg_ros.ros.run_description import (
    LAUNCHER_PID,
    NODE_EXIT_ERROR,
    NODE_EXIT_OK,
    NODE_EXIT_RUN_FAILED,
)
from uvg_ros.ros.teardown import end_process, exit_without_teardown, teardown_within
from uvg_ros.ros.topics import FIXED_FRAME, Topic
from uvg_ros.sim.controller import State

#: The node name the ROS graph gives an endpoint whose node's name it does not know (yet,
#: or any more).
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"
#: Exit statuses of the nodes (``run_description``: the launcher reads them too).
EXIT_OK, EXIT_ERROR, EXIT_RUN_FAILED = NODE_EXIT_OK, NODE_EXIT_ERROR, NODE_EXIT_RUN_FAILED
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>

_TYPES = {"bool": ParameterType.PARAMETER_BOOL, "int": ParameterType.PARAMETER_INTEGER,
          "double": ParameterType.PARAMETER_DOUBLE, "string": ParameterType.PARAMETER_STRING,
          "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
          "string_array": ParameterType.PARAMETER_STRING_ARRAY}
_PARAM_TYPES = {"bool": Parameter.Type.BOOL, "int": Parameter.Type.INTEGER,
                "double": Parameter.Type.DOUBLE, "string": Parameter.Type.STRING,
                "double_array": Parameter.Type.DOUBLE_ARRAY,
                "string_array": Parameter.Type.STRING_ARRAY}


def qos(topic: Topic, depth: int | None = None) -> QoSProfile:
    """The topic map's QoS for ``topic``: reliable, keep last, volatile or latched."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth or topic.depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if topic.latched
                      else DurabilityPolicy.VOLATILE)


def publisher(node, msg_type, topic: Topic):
    """``node``'s publisher of ``msg_type`` on ``topic`` with the topic map's QoS."""
    return node.create_publisher(msg_type, topic.name, qos(topic))


# --------------------------------------------------------------------------- parameters


def _descriptor(param: Param) -> ParameterDescriptor:
    notes = []
    if param.choices:
        notes.append(f"one of: {', '.join(param.choices)}")
    if param.lengths:
        notes.append(f"entries: {' or '.join(map(str, param.lengths))}")
    if param.range and param.kind == "double_array":
        notes.append(f"each in [{param.range[0]:g}, {param.range[1]:g}]")
    desc = ParameterDescriptor(name=param.name, type=_TYPES[param.kind],
                               description=param.description,
                               additional_constraints="; ".join(notes), read_only=True)
    if param.range and param.kind == "double":
        desc.floating_point_range = [FloatingPointRange(from_value=float(param.range[0]),
                                                        to_value=float(param.range[1]))]
    if param.range and param.kind == "int":
        desc.integer_range = [IntegerRange(from_value=int(param.range[0]),
                                           to_value=int(param.range[1]))]
    return desc


def declare(node, params) -> dict:
    """Declare ``params`` on ``node`` with descriptors; their values, checked.

    Raises ParameterError naming the parameter (wrong type, out of range, bad choice
    or array length)."""
    values = {}
    where = f"{node.get_name()}: "
    for param in params:
        empty = isinstance(param.default, list) and not param.default
        default = _PARAM_TYPES[param.kind] if empty else param.default
        try:
            node.declare_parameter(param.name, default, _descriptor(param))
        except (InvalidParameterTypeException, InvalidParameterValueException) as err:
            given = getattr(node, "_parameter_overrides", {}).get(param.name)
            if given is not None:
                param.check(given.value, where)  # raises with our wording
            raise ParameterError(f"{where}parameter '{param.name}': {err}") from None
        try:
            value = node.get_parameter(param.name).value
        except ParameterUninitializedException:
            value = []
        values[param.name] = param.check(list(value) if param.kind.endswith("array")
                                         else value, where)
    return values


def parse_wait_for(node_name: str, entries, publishers) -> list:
    """``wait_for_subscribers`` entries ('/topic=N') as [(publisher, N)], the publishers
    being the node's own; ParameterError naming the entry otherwise."""
    pubs = {p.topic_name: p for p in publishers}
    out = []
    for entry in entries:
        topic, _, count = entry.partition("=")
        if topic not in pubs or not count.isdigit():
            raise ParameterError(f"{node_name}: parameter 'wait_for_subscribers': {entry!r} "
                                 f"must be '/topic=N' with a topic of {', '.join(pubs)}")
        out.append((pubs[topic], int(count)))
    return out


def subscribers_ready(wait_for) -> bool:
    """Whether each (publisher, N) of ``parse_wait_for`` has matched N subscriptions."""
    return all(pub.get_subscription_count() >= need for pub, need in wait_for)


def data_file(node_name: str, value: str, param: str) -> Path:
    """A file named by a parameter (see node_params.resolve_data_file), or ParameterError."""
    try:
        return resolve_data_file(value)
    except ParameterError as err:
        raise ParameterError(f"{node_name}: parameter '{param}': {err}") from None


def check_params_files(node_name: str, argv: list[str]):
    """Every ``--params-file`` in ``argv`` exists and is a parameter file whose section
    for this node names only its parameters (rcl would ignore a typo silently)."""
    known = spec(node_name) if node_name in NODES else None
    args = list(argv)
    for i, arg in enumerate(args):
        if arg != "--params-file":
            continue
        if i + 1 >= len(args):
            raise ParameterError("--params-file needs a file name")
        sections = read_params_file(args[i + 1])
        for section, values in sections.items():
            if section.split("/")[-1] != node_name or known is None:
                continue
            for key in values:
                if key not in known and key != "use_sim_time":
                    raise ParameterError(f"{args[i + 1]}: {node_name}: '{key}' is not a "
                                         f"parameter of {node_name} "
                                         f"(known: {', '.join(sorted(known))})")


# --------------------------------------------------------------------------- messages


def to_time(ns: int) -> Time:
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def set_time(stamp, ns: int):
    """Set the builtin_interfaces/Time ``stamp`` in place to ``ns`` nanoseconds."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def from_time(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


#: The numeric fields of /biped_state that change from one state to the next (the
#: simulator's FixedLayout and the controllers' readers of it).
STATE_FIELDS = ("header.stamp.sec", "header.stamp.nanosec", "seq", "stance_leg", "position",
                "velocity", "effort", "effort_stamp.sec", "effort_stamp.nanosec")


def state_template(n: int, held: bool = True) -> BipedState:
    """A /biped_state message as biped_sim sends it (names of ``n`` coordinates, the
    fixed frame; with ``held``, the motor names and their torques; numbers 0): the
    layouts its writer and its readers share. The first state holds no torques."""
    motors = list(MOTOR_NAMES) if held else []
    msg = BipedState(name=list(coordinate_names(n)), position=[0.0] * n,
                     velocity=[0.0] * n, effort_name=motors, effort=[0.0] * len(motors))
    msg.header.frame_id = FIXED_FRAME
    return msg


def command_template(label: str) -> EffortCommand:
    """An /effort_command as the controller labelled ``label`` sends it."""
    return EffortCommand(name=list(MOTOR_NAMES), effort=[0.0] * len(MOTOR_NAMES),
                         controller=label)


#: The numeric fields of /effort_command that change from one command to the next.
COMMAND_FIELDS = ("header.stamp.sec", "header.stamp.nanosec", "state_seq", "effort")
#: Fixed layouts a reader of serialised messages keeps (one per message size): the
#: simulator's first state (no torques yet) and every later one are two.
READER_LAYOUTS = 4


class LayoutReader:
    """Serialised messages of ``msg_type`` (a raw subscription's bytes), read through a
    ``FixedLayout`` (of ``fields``) of an earlier message of the same shape where one
    matches, deserialised where none does: the first of each shape (which then gives
    its layout, READER_LAYOUTS at most) and any message whose strings differ.
    ``read(data)`` returns ``(layout, None)`` when a layout matches, else
    ``(None, message)``; a message object passes through as ``(None, data)``.
    ``learn(msg)`` makes the layout of a message expected later now: making one takes
    a few ms, which in a realtime run at 1 kHz cost 5 deadlines when the first
    messages of the loop taught the layouts. ``stamp(layout, data)``: the header stamp
    (sec, nanosec) through the layout."""

    def __init__(self, msg_type, fields):
        self.msg_type, self.fields = msg_type, tuple(fields)
        self._layouts: dict[int, FixedLayout | None] = {}  # by size; None: none possible

    def read(self, data) -> tuple:
        if not isinstance(data, bytes):
            return None, data
        layout = self._layouts.get(len(data))
        if layout is not None and layout.matches(data):
            return layout, None
        msg = deserialize_message(data, self.msg_type)
        self._learn(msg, len(data))
        return None, msg

    def learn(self, msg):
        self._learn(msg, len(serialize_message(msg)))

    def _learn(self, msg, size: int):
        if size in self._layouts or len(self._layouts) >= READER_LAYOUTS:
            return
        try:
            layout = FixedLayout(msg, self.fields)
            layout.prepare_reading()
        except LayoutError:  # e.g. a sequence too short for a field: stays slow
            layout = None
        self._layouts[size] = layout

    @staticmethod
    def stamp(layout: FixedLayout, data: bytes) -> tuple[int, int]:
        return (layout.unpack(data, "<i", "header.stamp.sec"),
                layout.unpack(data, "<I", "header.stamp.nanosec"))


class StateReader:
    """BipedState (``/biped_state``) -> library State, for the coordinates of ``model``.
    Every message is checked (array lengths, finite values, the stance leg), not only
    the first of a name list, so a short array, a NaN or a stance leg of 0 is a UvgError,
    not a crash or a NaN torque.

    ``fields(data)`` takes a BipedState or its CDR bytes (a raw subscription's, read
    through a ``LayoutReader``) and returns (stamp (sec, nanosec), names, position,
    velocity, stance_leg); ``state(fields)`` checks them and makes the State;
    calling the reader on a message or its bytes does both. ``raw``: a reader of a raw
    subscription, which makes the layouts of the simulator's two state shapes (without
    and with held torques) before any state comes."""

    def __init__(self, model, raw: bool = False):
        self.names = list(coordinate_names(model.n))
        self._index: list | None = None  # None: the names in our order
        self._key: list | None = None
        self._raw = LayoutReader(BipedState, STATE_FIELDS)
        for held in (False, True) if raw else ():
            self._raw.learn(state_template(model.n, held))

    def fields(self, data) -> tuple:
        layout, msg = self._raw.read(data)
        if layout is not None:
            return (LayoutReader.stamp(layout, data), layout.template.name,
                    layout.read(data, "position"), layout.read(data, "velocity"),
                    layout.unpack(data, "<B", "stance_leg"))
        return ((msg.header.stamp.sec, msg.header.stamp.nanosec), msg.name, msg.position,
                msg.velocity, msg.stance_leg)

    def __call__(self, msg) -> State:
        return self.state(self.fields(msg))

    def state(self, fields) -> State:
        (sec, nanosec), key, pos, vel, stance = fields
        pos, vel = np.array(pos, float), np.array(vel, float)
        if len(pos) != len(key) or len(vel) != len(key):
            raise UvgError(f"biped state has {len(key)} names but {len(pos)} positions and "
                           f"{len(vel)} velocities")
        if not (all_finite(pos) and all_finite(vel)):
            bad = [f"{n} {kind} {x}" for kind, values in (("position", pos), ("velocity", vel))
                   for n, x in zip(key, values.tolist(), strict=True) if not math.isfinite(x)]
            raise UvgError(f"biped state holds non-finite values: {', '.join(bad)}")
        if key != self._key:
            missing = [n for n in self.names if n not in key]
            if missing:
                raise UvgError(f"biped state lacks {missing}")
            index = [key.index(n) for n in self.names]
            self._index = None if index == list(range(len(key))) else index
            self._key = list(key)
        if stance not in (1, 2):
            raise UvgError(f"stance_leg {stance} is not 1 or 2")
        t = sec + 1e-9 * nanosec
        if self._index is not None:
            pos, vel = pos[self._index], vel[self._index]
        return State(t, pos, vel, int(stance))


# --------------------------------------------------------------------------- realtime


def apply_realtime_priority(priority: int, warn, tasks=None, set_scheduler=None) -> bool:
    """Put every thread of this process under SCHED_FIFO at ``priority`` (1-99; 0: leave
    the normal scheduler); whether it took. The threads are DDS's receive and event
    threads as well as Python's (threads started later inherit it from theirs). At 1 kHz
    on two shared cores, the loop's processes otherwise wait behind the bookkeeping and
    whatever else runs: measured, 8.3-13.5 % of the deadlines missed at the normal
    scheduler and 0.67-2.82 % at FIFO 50 (docs/ros_graph.md, "Realtime scheduling").
    A refusal (no CAP_SYS_NICE, no rtprio limit) or a system without SCHED_FIFO is one
    ``warn(line)`` and the normal scheduler: the run goes on. ``tasks`` (thread ids, default
    /proc/self/task) and ``set_scheduler`` (default os.sched_setscheduler) for tests."""
    if priority <= 0:
        return False
    setter = set_scheduler or getattr(os, "sched_setscheduler", None)
    policy = getattr(os, "SCHED_FIFO", None)
    if setter is None or policy is None:
        warn(f"realtime_priority {priority} not applied: this system has no SCHED_FIFO; "
             "running at the normal scheduler")
        return False
    if tasks is None:
        tasks = [int(t) for t in os.listdir("/proc/self/task")]
    try:
        for tid in tasks:
            try:
                setter(tid, policy, os.sched_param(priority))
            except ProcessLookupError:  # a thread that ended since the listing
                continue
    except OSError as err:
        warn(f"realtime_priority {priority} not applied ({err.strerror}): running at the "
             "normal scheduler; SCHED_FIFO needs CAP_SYS_NICE or an rtprio limit "
             "(limits.conf)")
        return False
    return True


class _SchedAttr(ctypes.Structure):
    """struct sched_attr of sched_setattr(2), its first version (48 bytes)."""

    _fields_ = [("size", ctypes.c_uint32), ("sched_policy", ctypes.c_uint32),
                ("sched_flags", ctypes.c_uint64), ("sched_nice", ctypes.c_int32),
                ("sched_priority", ctypes.c_uint32), ("sched_runtime", ctypes.c_uint64),
                ("sched_deadline", ctypes.c_uint64), ("sched_period", ctypes.c_uint64)]


#: sched_setattr's system call number by machine (glibc has no wrapper for it).
_SYS_SCHED_SETATTR = {"x86_64": 314, "aarch64": 274}


def set_fair_slice(tid: int, slice_ns: int):
    """Thread ``tid`` under SCHED_OTHER with the slice ``slice_ns`` and its nice value as
    it was (sched_setattr sets both); OSError on a refusal."""
    number = _SYS_SCHED_SETATTR.get(os.uname().machine)
    if number is None or not hasattr(os, "SCHED_OTHER"):
        raise OSError(errno.ENOSYS, f"no sched_setattr for {os.uname().machine}")
    attr = _SchedAttr(ctypes.sizeof(_SchedAttr), os.SCHED_OTHER, 0,
                      os.getpriority(os.PRIO_PROCESS, tid), 0, slice_ns, 0, 0)
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.syscall(number, tid, ctypes.byref(attr), 0) != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code))


def apply_sched_slice(slice_us: int, warn, tasks=None, set_slice=None) -> bool:
    """Ask for ``slice_us`` us slices (0: leave the kernel's) for every thread of this
    process under the normal scheduler; whether it took. EEVDF (Linux 6.12+) lets a
    woken thread with a shorter slice take the core from a running one with a longer
    slice at once. In lockstep the simulator publishes its bookkeeping (batch, views,
    markers) right after the state, and the controller was often woken on that same core
    (the kernel packs tasks onto few vCPUs here): it waited ~130 us instead of ~55 for
    the state (docs/ros_graph.md, "Scheduler slices"). A refusal or an older system is
    one ``warn(line)`` and the default slice: the run goes on. ``tasks`` (thread ids,
    default /proc/self/task) and ``set_slice(tid, ns)`` (default set_fair_slice) for
    tests."""
    if slice_us <= 0:
        return False
    setter = set_slice or set_fair_slice
    if tasks is None:
        tasks = [int(t) for t in os.listdir("/proc/self/task")]
    try:
        for tid in tasks:
            try:
                setter(tid, slice_us * 1000)
            except ProcessLookupError:  # a thread that ended since the listing
                continue
    except OSError as err:
        warn(f"sched_slice_us {slice_us} not applied ({err.strerror}): running with the "
             "kernel's default slice (custom slices need Linux 6.12 or newer)")
        return False
    return True


def steady_timer(node, period: float, callback):
    """A timer of ``node`` on the steady clock (time.monotonic's), not the system clock a
    node's timers use by default: a clock step would shift every tick."""
    return node.create_timer(period, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


class TickSchedule:
    """Ticks at ``T0 + k period`` on the steady clock (``time.monotonic``), ``T0`` when
    :meth:`start` is called (right before the timer is created).

    ``tick()`` when a tick runs: the index of the scheduled time it serves (the latest
    one not after now, never the same twice), its lateness (s, the jitter) kept in
    ``lateness``; scheduled times with no tick of their own (rcl's timer skips the
    periods it missed) count as ``overruns``."""

    def __init__(self, period: float):
        self.period = period
        self.t0 = 0.0
        self.index = 0
        self.overruns = 0
        self.lateness = Samples()

    def start(self, now: float | None = None):
        self.t0 = time.monotonic() if now is None else now
        self.index = 0

    def tick(self, now: float | None = None) -> int:
        now = time.monotonic() if now is None else now
        due = int((now - self.t0) / self.period)
        index = max(self.index + 1, due)
        self.overruns += index - self.index - 1
        self.index = index
        self.lateness.add(now - (self.t0 + index * self.period))
        return index


def take_queued(subscription, callback) -> int:
    """Take the messages waiting in ``subscription``'s reader and pass each to
    ``callback(msg, info)`` now, ahead of the executor; returns how many.

    For a tick that runs while the command it checks for is already here: executors
    dispatch a due timer before a waiting message, so the tick would see no command
    and count a miss for a reply that did arrive in time. The executor later finds the
    reader empty and skips it."""
    taken = 0
    with subscription.handle:
        while True:
            pair = subscription.handle.take_message(subscription.msg_type, subscription.raw)
            if pair is None:
                return taken
            callback(*pair)
            taken += 1


class Samples:
    """Durations (s) kept as they come; percentiles at the end (a run is <= 1e6)."""

    def __init__(self):
        self.values: list[float] = []

    def add(self, value: float):
        self.values.append(value)

    def __len__(self) -> int:
        return len(self.values)

    def percentile_us(self, q: float) -> int:
        """The ``q`` percentile in whole microseconds, -1 without samples."""
        if not self.values:
            return -1
        return int(round(1e6 * float(np.percentile(self.values, q))))

    def count_above(self, limit: float) -> int:
        return int(np.count_nonzero(np.asarray(self.values) > limit))


def info_callbacks_as_pairs(node):
    """Let ``node``'s subscriptions with message info run on rclpy 9.1's EventsExecutor.

    That executor calls such a callback with one argument, the (message, info) pair
    ``take_message`` returns, where the other executors pass two (rclpy's later
    releases fixed it); the callback is wrapped to take the pair. Call it for
    subscriptions that exist when the node is added to the executor (every node here
    creates those in its constructor)."""
    for sub in node.subscriptions:
        if sub._callback_type is not Subscription.CallbackType.WithMessageInfo or \
                getattr(sub._callback, "takes_pair", False):
            continue
        callback = sub._callback

        def on_pair(pair, info=None, _callback=callback):
            return _callback(*pair) if info is None else _callback(pair, info)

        on_pair.takes_pair = True  # type: ignore[attr-defined]
        sub._callback = on_pair  # the setter would re-derive the callback type


def process_age() -> float:
    """Seconds since this process started (Linux: /proc), nan where unknown."""
    try:
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return uptime - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return float("nan")


#: How long (s) the run loop lets the executor dispatch callbacks before it looks at the
#: node's ``finished`` and the stop flag again (a signal's Python handler runs at the
#: next callback or at the slice's end).
SPIN_SLICE_S = 0.01


def spin_slice(executor, seconds: float = SPIN_SLICE_S):
    """Run ``executor``'s callbacks for ``seconds`` in its own loop (C++ for the
    EventsExecutor). ``spin_once`` returned to Python after every callback: in lockstep,
    with a callback per message, that cost the loop ~7 % of its rate (docs/ros_graph.md,
    "Throughput of the lockstep loop"). A fresh future each time: the executor adds a
    done-callback to the one it is given, which a shared never-done future would
    collect for the whole run."""
    executor.spin_until_future_complete(Future(), timeout_sec=seconds)


def make_executor(kind: str = DEFAULT_EXECUTOR, context=None):
    """An rclpy executor: ``events`` (EventsExecutor, rclpy.experimental) or
    ``single_threaded``."""
    if kind == "events":
        from rclpy.experimental.events_executor import EventsExecutor

        return EventsExecutor(context=context)
    if kind == "single_threaded":
        return SingleThreadedExecutor(context=context)
    raise ParameterError(f"unknown executor {kind!r} (events or single_threaded)")


# --------------------------------------------------------------------------- running


def die_with_launcher() -> bool:
    """When started by ``uvg-ros run``: SIGTERM to this process when the launcher ends.

    Takes ``LAUNCHER_PID`` out of ``os.environ``. Returns False if the launcher has
    already gone (between its fork and this call), True otherwise. The death signal is
    the kernel's, so it comes even after a SIGKILL of the launcher (strictly: when the
    launcher's thread that started this process ends, its main thread); SIGTERM is a
    signal every node stops on cleanly (the recorder finalises its file). Set here
    rather than in a Popen ``preexec_fn``: the launcher has threads by then (DDS,
    OpenBLAS), and Python code between fork and exec may deadlock on their locks; the
    getppid check covers the moment between the fork and this call."""
    launcher = os.environ.pop(LAUNCHER_PID, "")
    if not launcher or not sys.platform.startswith("linux"):
        return True
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")
    # Asked after prctl: a launcher that died before it is no longer our parent.
    return os.getppid() == int(launcher)


class _Stop:
    requested = False
    signal_name = ""


def run(node_class, node_name: str, args=None) -> int:
    """Create ``node_class()`` and spin it until it is ``finished`` or a signal stops it.

    ``node_class`` may be a sequence of classes: their nodes share one executor in this
    process (the first one's ``executor`` parameter picks it) and the process ends when
    the first is finished. A node provides ``finished`` (bool), ``exit_code`` and
    ``close(reason, spin)``, called once with the context still alive (``spin(timeout_s)``
    runs callbacks, e.g. to take queued messages), the first node's first. The process
    then tears DDS down and ends with the exit status (the first non-zero of the nodes',
    in order; ``teardown.end_process``); a bad parameter file returns EXIT_ERROR before
    anything starts, and a bug propagates with its traceback."""
    classes = list(node_class) if isinstance(node_class, (list, tuple)) else [node_class]
    rosenv.prepare_current_process()  # the ament index needs AMENT_PREFIX_PATH
    argv = list(sys.argv if args is None else args)
    stop = _Stop()
    try:
        for cls in classes:
            check_params_files(getattr(cls, "NAME", node_name) or node_name, argv)
    except UvgError as err:
        print(f"{node_name}: {err}", file=sys.stderr)
        return EXIT_ERROR

    def on_signal(signum, _frame):
        stop.requested = True
        stop.signal_name = signal.Signals(signum).name

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, on_signal)
    nodes: list = []
    code = EXIT_ERROR
    bug: BaseException | None = None
    try:
        if not die_with_launcher():  # after the handlers: its SIGTERM is a clean stop
            print(f"{node_name}: uvg-ros run ended before this node started",
                  file=sys.stderr)
            return EXIT_ERROR
        try:
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        except _rclpy.RCLError as err:
            first = str(err).split(", at ")[0]
            print(f"{node_name}: cannot start: {first}", file=sys.stderr)
            return EXIT_ERROR
        try:
            for cls in classes:
                nodes.append(cls())
        except UvgError as err:
            message = str(err)
            name = getattr(cls, "NAME", node_name) or node_name
            if not message.startswith(f"{name}:"):
                message = f"{name}: {message}"
            print(message, file=sys.stderr)
            return EXIT_ERROR
        main = nodes[0]
        # after the nodes: their DDS participant's threads exist by now
        priority = max(getattr(n, "realtime_priority", 0) for n in nodes)
        if apply_realtime_priority(priority, main.get_logger().warning):
            main.get_logger().info(f"SCHED_FIFO priority {priority} for this process")
            for node in nodes:  # for the nodes that report it (biped_sim's status)
                if hasattr(node, "applied_priority"):
                    node.applied_priority = priority
        else:  # the normal scheduler: short slices for the loop's nodes
            slice_us = min((n.sched_slice_us for n in nodes
                            if getattr(n, "sched_slice_us", 0)), default=0)
            if apply_sched_slice(slice_us, main.get_logger().warning):
                main.get_logger().info(f"scheduler slice {slice_us} us for this process")
        executor = make_executor(getattr(main, "values", {}).get("executor", DEFAULT_EXECUTOR))
        for node in nodes:
            if not isinstance(executor, SingleThreadedExecutor):
                info_callbacks_as_pairs(node)
            executor.add_node(node)
        reason = "finished"
        try:
            while not main.finished:
                if stop.requested:
                    reason = stop.signal_name
                    break
                spin_slice(executor)
        except ExternalShutdownException:
            reason = "context shut down"
        for node in nodes:
            node.close(reason, lambda timeout: executor.spin_once(timeout_sec=timeout))
        code = next((n.exit_code for n in nodes if n.exit_code), EXIT_OK)
        return code
    except BaseException as err:  # a bug: it keeps its traceback (after the teardown)
        bug = err
        raise
    finally:
        def teardown():
            for node in reversed(nodes):
                try:
                    node.destroy_node()
                except Exception:  # noqa: BLE001 (the context may already be gone)
                    pass
            rclpy.try_shutdown()

        if not teardown_within(teardown):  # everything of the run is written by now
            exit_without_teardown(node_name, code)
        # And the process ends here, past its DDS teardown, without Python's own
        # finalisation (the executor's destructor, rclpy's exit handlers): in a CI run
        # of stop 30 a controller that had logged its stop and torn down sat there past
        # the launcher's 8 s grace, with nothing left to do, and was killed.
        if bug is None:
            end_process(code)
