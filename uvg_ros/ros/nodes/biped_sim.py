"""biped_sim: the hybrid simulator as a ROS 2 node (``uvg_ros.sim.session.SimSession``).

Publishes the state on ``/biped_state`` (the control loop's full state, with the torques
held over the period that led to it, after limits) and, right after
it, as standard messages on ``/joint_states``, ``/base_pose`` and ``/base_twist`` (see
``uvg_ros.ros.topics`` for the convention), sim time on ``/clock``, ``/gait_events``
(each heelstrike and the run's end), ``/sim_status`` (periodic, and latched at the end) and
``/biped_markers``; applies ``/effort_command`` (zero-order hold for one control
period).

Modes (parameter ``mode``):

* ``lockstep`` (default): publish a state, wait for the command that echoes its stamp,
  hold it for one control period, publish the next state. Deterministic, and as fast as
  the graph allows. Until the first reply the current state is re-sent every
  ``resend_period`` (a message right after discovery can be lost); if no valid reply
  comes within ``startup_timeout`` (first) or ``command_timeout`` (later), the run ends
  with status ``controller_timeout``.
* ``realtime``: after the first reply, a steady-clock timer ticks every control period
  (``common.TickSchedule``: ticks at ``T0 + k P``, no drift). Tick ``k`` publishes the
  state of simulated time ``t0 + k P``. The command answering it, on arrival, is
  applied at once: the next state is integrated while the period runs and published
  at the next tick. **Deadline**: the command answering a state must have arrived
  when the next tick runs; otherwise the period holds the newest valid command that
  did arrive (an older state's) and the state counts as a *missed deadline*. (A state
  leaves at its tick plus that tick's lateness, so for ticks on time this is "a reply
  later than one period after the state was sent"; ``late_replies`` counts exactly
  that, from each reply's latency, sent to received, on this node's steady clock, a
  reply that came after the next state's included.)
  A scheduled tick that never ran (the process was busy past the next one: the
  simulated time falls behind the wall clock by a period) is an *overrun*; a tick's
  *jitter* is how late it ran. The final SimStatus detail carries ``deadlines=``
  (states that had one; the periodic ones this alone), ``late_replies=``,
  ``jitter_p50_us=``/``jitter_p99_us=`` and ``reply_p50_us=``/``reply_p99_us=``.
  /clock is not published in realtime (the wall clock is the run's clock), and
  /biped_markers at ``marker_period`` as in lockstep.
  ``realtime_priority`` (> 0) puts the process under SCHED_FIFO (``common.run``), in
  this mode only; the status detail's ``priority=`` says what took (0: none).

The hot path is one message each way per period: /biped_state out, to the controller
alone, the command back. Both go as CDR bytes with only their numbers written or read
(``uvg_ros.ros.fixed_layout``; the controller's side in ``controller_node``): converting
message objects, strings and all, on both sides held lockstep at ~0.5 of the bare
ping-pong. The torques actually held ride in /biped_state (``effort``: from
the previous state to this one) rather than in a message of their own, which cost the
simulator, the COT monitor and the recorder one message each per period. The COT
monitor and the recorder take every state from ``/biped_state_batch`` instead: the
states of ``state_batch`` periods in one message (and the rest at the run's end, before
its end event), since each reader of a message costs the publisher and the reader a DDS
send and take (docs/ros_graph.md, "Batched states"). The other messages of a period
(the standard views /joint_states, /base_pose and /base_twist, /gait_events, /clock,
markers) go out after the state,
off the path the controller waits on; a re-sent state is /biped_state alone. The views
come every ``views_period`` s of sim time (default 0.01 s, 100 Hz, as a ros2_control
joint_state_broadcaster typically runs): three more messages with every 1 kHz state
would cost the lockstep loop 15-25 % of its rate on a 2-core machine (measured:
docs/ros_graph.md, "Throughput of the state messages"). Markers come every
``marker_period`` s, a period later when they fall on a state with views, so that no
tick carries both (those ticks held up most of the 1 kHz deadlines still missed). Where the
node's time goes per period (simulation step, building and publishing messages,
taking commands) is logged when the run ends (``time per period``).

Start-up: the initial state (UVG's start on the passive fixed point at ``a_star_deg``,
``uvg_ros.gait.walk.uvg_setup``) is computed once per design, a* and library code and
kept in the design cache (``start_states.json`` next to the generated C), so a
warm start publishes its first state as soon as the other nodes listen. A first run
logs what it is doing (code generation, the gait search) as it goes.

Commands with the wrong length, wrong joint names, non-finite values, or a stamp that
answers no current state are rejected: counted, logged, never applied. Answers to a
state already answered (after a re-send) are counted as duplicates and dropped. A
rejected command from a publisher that is not a controller node of the run (its
endpoint looked up on the graph by the message's publisher GID) also counts as
``foreign_rejected=`` in the status detail: ``uvg-ros run`` fails on those.
Torques beyond ``torque_limits`` are clamped and counted.

Exit status: 0 when the run is done (or stopped by a signal), 2 when it ended in a
failure mode or a controller timeout, 1 on a parameter error.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from array import array
from collections import defaultdict, deque
from dataclasses import fields
from pathlib import Path

import numpy as np
from geometry_msgs.msg import Point, PoseStamped, TwistStamped
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from uvg_ros_msgs.msg import BipedState, BipedStateBatch, EffortCommand, GaitEvent, SimStatus
from visualization_msgs.msg import Marker, MarkerArray

import uvg_ros
from uvg_ros.errors import ParameterError
from uvg_ros.model import params as biped_params
from uvg_ros.model.cache import cache_dir, store_json_entry
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import model_fingerprint
from uvg_ros.model.names import MOTOR_NAMES, coordinate_names
from uvg_ros.model.stick import stick_points
from uvg_ros.ros import topics
from uvg_ros.ros.fixed_layout import FixedLayout
from uvg_ros.ros.node_params import BIPED_SIM, CONTROLLERS
from uvg_ros.ros.nodes import common
from uvg_ros.ros.nodes.common import (
    COMMAND_FIELDS,
    EXIT_OK,
    EXIT_RUN_FAILED,
    STATE_FIELDS,
    UNKNOWN_NODE_NAME,
    LayoutReader,
    Samples,
    TickSchedule,
    declare,
    from_time,
    publisher,
    qos,
    set_time,
    to_time,
)
from uvg_ros.sim.session import (
    CONTROLLER_TIMEOUT,
    DONE,
    INTERRUPTED,
    CommandRejected,
    SimSession,
    check_command,
    stamp_ns,
)
from uvg_ros.sim.simulator import SimConfig

NAME = "biped_sim"


def initial_state(values: dict, params, model: BipedModel, log=print):
    """(q0, dq0, stance) from the parameters, else UVG's start (uvg_ros.gait.walk.uvg_setup)
    from the start cache or, on a miss, computed (``log`` says so) and cached."""
    q, dq = values["initial_q"], values["initial_dq"]
    if q:
        if len(q) != model.n or len(dq) != model.n:
            raise ParameterError(f"{NAME}: parameters 'initial_q' and 'initial_dq' need "
                                 f"{model.n} entries each for this biped (got {len(q)} and "
                                 f"{len(dq)})")
        return np.array(q), np.array(dq), values["initial_stance"]
    if dq:
        raise ParameterError(f"{NAME}: parameter 'initial_dq' is set but 'initial_q' is not")
    key = start_key(params, values["a_star_deg"])
    cached = start_cache_get(key, model.n)
    if cached is not None:
        return cached
    log(f"no cached start for {params.name} at a* = {values['a_star_deg']:g} deg: finding "
        "the passive gait (Newton on the step map; a first run also generates and "
        "compiles its C code), once per design")
    from uvg_ros.gait.passive import find_passive_gait, passive_model  # scipy.optimize:
    from uvg_ros.gait.walk import uvg_setup  # imported only when there is a search to do

    started = time.monotonic()
    gait = find_passive_gait(passive_model(params), math.radians(values["a_star_deg"]))
    q0, dq0, stance = uvg_setup(model, gait).initial
    start = np.asarray(q0, float), np.asarray(dq0, float), int(stance)
    start_cache_put(key, start)
    log(f"passive gait found in {time.monotonic() - started:.1f} s; start cached in "
        f"{start_file()}")
    return start


#: The library code the start depends on: its hash is part of the cache key, so a
#: changed model, simulator, gait search or controller never reuses an old start.
_START_CODE = ("model", "sim", "gait", "control")


def start_key(params, a_star_deg: float) -> str:
    """Cache key of UVG's start: the design's fingerprint, a* and the library code."""
    digest = hashlib.sha256(json.dumps({"params": model_fingerprint(params),
                                        "a_star_deg": round(float(a_star_deg), 12)},
                                       sort_keys=True).encode())
    root = Path(uvg_ros.__file__).parent
    for package in _START_CODE:
        for source in sorted((root / package).glob("*.py")):
            digest.update(source.name.encode())
            digest.update(source.read_bytes())
    return digest.hexdigest()[:32]


def start_file() -> Path:
    return cache_dir() / "start_states.json"


def start_cache_get(key: str, n: int):
    """The cached (q0, dq0, stance) for ``key``, None if absent or malformed."""
    try:
        entry = json.loads(start_file().read_text())[key]
        q0, dq0 = np.array(entry["q0"], float), np.array(entry["dq0"], float)
        stance = int(entry["stance"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if q0.shape != (n,) or dq0.shape != (n,) or stance not in (1, 2) or \
            not (np.all(np.isfinite(q0)) and np.all(np.isfinite(dq0))):
        return None
    return q0, dq0, stance


def start_cache_put(key: str, start):
    q0, dq0, stance = start
    store_json_entry(start_file(), key, {"q0": [float(x) for x in q0],
                                         "dq0": [float(x) for x in dq0],
                                         "stance": int(stance)})


def sim_config(integrator: str) -> SimConfig | None:
    """The simulator settings for parameter ``integrator``: ``auto`` is the compiled
    integrator when the library has one (``SimConfig.integrator``), else scipy's."""
    has = "integrator" in {f.name for f in fields(SimConfig)}
    if integrator == "auto":
        return SimConfig(integrator="compiled") if has else None  # type: ignore[call-arg]
    if not has:
        if integrator == "scipy":
            return None
        raise ParameterError(f"{NAME}: parameter 'integrator': {integrator!r} is not "
                             "available in this uvg_ros (scipy only)")
    return SimConfig(integrator=integrator)  # type: ignore[call-arg]


#: Line colours (r, g, b) of the stick figure's parts.
PART_COLOURS = {"leg1": (0.2, 0.4, 1.0), "leg2": (1.0, 0.4, 0.2), "torso": (0.2, 0.8, 0.3)}


def marker_array(parts: list[str], points: dict[str, int]) -> MarkerArray:
    """/biped_markers' message: a line strip per part (``points[part]`` points, as
    ``stick_points`` gives them) and the ground, 4 m long; stamps and point coordinates
    are filled in at each publish (``BipedSim.maybe_publish_markers``)."""
    array = MarkerArray()
    for i, part in enumerate(parts):
        m = Marker()
        m.header.frame_id = topics.FIXED_FRAME
        m.ns, m.id, m.type, m.action = "biped", i, Marker.LINE_STRIP, Marker.ADD
        m.pose.orientation.w = 1.0
        m.scale.x = 0.02
        m.color.r, m.color.g, m.color.b = PART_COLOURS[part]
        m.color.a = 1.0
        m.points = [Point() for _ in range(points[part])]
        array.markers.append(m)
    ground = Marker()
    ground.header.frame_id = topics.FIXED_FRAME
    ground.ns, ground.id, ground.type = "ground", 0, Marker.LINE_STRIP
    ground.pose.orientation.w = 1.0
    ground.scale.x = 0.01
    ground.color.r = ground.color.g = ground.color.b = 0.5
    ground.color.a = 1.0
    ground.points = [Point(), Point()]
    array.markers.append(ground)
    return array


class Spent:
    """Wall time (s) per part of the node's work, for the end-of-run breakdown."""

    def __init__(self):
        self.total: defaultdict[str, float] = defaultdict(float)

    def add(self, part: str, since: float) -> float:
        now = time.perf_counter()
        self.total[part] += now - since
        return now

    def line(self, periods: int) -> str:
        periods = max(periods, 1)
        return ", ".join(f"{part} {1e6 * t / periods:.0f}" for part, t in self.total.items())


class BipedSim(Node):
    NAME = NAME

    def __init__(self):
        super().__init__(NAME)
        v = self.values = declare(self, BIPED_SIM)
        biped_file = common.data_file(NAME, v["biped_file"], "biped_file")
        self.params = biped_params.load(biped_file)
        log = self.get_logger().info
        log(f"building the model of {self.params.name} (a first run generates and compiles "
            "its C code)")
        self.model = BipedModel(self.params)
        q0, dq0, stance = initial_state(v, self.params, self.model, log)
        self.session = SimSession(self.model, math.radians(v["slope_deg"]),
                                  v["control_period"], q0, dq0, stance, steps=v["steps"],
                                  max_time=v["max_time"], limits=np.array(v["torque_limits"]),
                                  config=sim_config(v["integrator"]))
        self.names = list(coordinate_names(self.model.n))
        self.joint_names = topics.joint_names(self.model.n)
        self.lockstep = v["mode"] == "lockstep"
        # read by common.run, which applies it to the process and sets ``applied_priority``
        self.realtime_priority = 0 if self.lockstep else v["realtime_priority"]
        self.sched_slice_us = v["sched_slice_us"]  # common.run: without SCHED_FIFO
        self.applied_priority = 0
        self.finished = False
        self.exit_code = EXIT_OK
        self.phase = "discovery"          # -> running -> ended
        self.started_wall = time.monotonic()
        self.awaiting: int | None = None  # stamp (ns) of the state waiting for its command
        self.state_wire: bytes | None = None  # the awaited state as sent
        self.sent_wall = 0.0              # when the awaited state was first sent
        self.last_send = 0.0
        self.first_reply = False
        self.last_valid_wall = 0.0
        self.answered: deque[int] = deque(maxlen=16)  # recent stamps already answered
        # realtime: when recent states were sent (stamp ns -> wall s), so that a reply
        # that comes after the next state, past its deadline, is timed too
        self.sent_at: dict[int, float] = {}
        self.pending: tuple | None = None  # realtime: (stamp, tau) newest valid command
        self.held_stamp = -1
        self.held: tuple | None = None    # (stamp ns, tau): torques held from that state on
        self.foreign_rejected = 0
        self.publisher_kinds: dict[bytes, bool] = {}  # command publisher GID -> a controller?
        self.last_marker_t = self.last_clock_t = self.last_views_t = -math.inf
        self.markers: MarkerArray | None = None  # built at the first, then updated
        self.clocks_published = 0  # /clock is thinned to clock_period (none in realtime)
        self.startup_s = math.nan         # process start -> first state sent
        # realtime
        self.schedule = TickSchedule(v["control_period"])
        # the next state, integrated, due at the tick: (wire, stamp ns, message)
        self.next_msg: tuple | None = None
        self.deadlines = 0                # states that had a deadline
        self.reply_latency = Samples()    # s, state sent -> its command received
        self.spent = Spent()

        self.pub_state = publisher(self, BipedState, topics.BIPED_STATE)
        # every state once more, in batches, for the bookkeeping (COT monitor, recorder)
        self.pub_batch = publisher(self, BipedStateBatch, topics.BIPED_STATE_BATCH)
        self.batch: list[BipedState] = []  # states sent since the last batch
        # the reused state messages (see state_message)
        self.ring = [BipedState(name=self.names) for _ in range(v["state_batch"] + 1)]
        for msg in self.ring:
            msg.header.frame_id = topics.FIXED_FRAME
        self.ring_next = 0
        # /biped_state goes out as CDR bytes written in place (see state_encoded)
        # and the first state's (no torques held yet) too, so that the one-off ~2 ms of
        # the first publish of bytes falls before the run, not on the first realtime tick
        self.wires = {held: FixedLayout(common.state_template(self.model.n, held),
                                        STATE_FIELDS) for held in (False, True)}
        self.wire_views = {held: [wire.view(f) for f in STATE_FIELDS]
                           for held, wire in self.wires.items()}
        self.batches_published = 0
        # views of the state for standard tools, every views_period
        self.pub_joints = publisher(self, JointState, topics.JOINT_STATES)
        self.pub_pose = publisher(self, PoseStamped, topics.BASE_POSE)
        self.pub_twist = publisher(self, TwistStamped, topics.BASE_TWIST)
        self.views_published = 0  # states sent as /joint_states, /base_pose, /base_twist
        self.pub_clock = publisher(self, Clock, topics.CLOCK)
        self.pub_events = publisher(self, GaitEvent, topics.GAIT_EVENTS)
        self.pub_status = publisher(self, SimStatus, topics.SIM_STATUS)
        self.pub_markers = publisher(self, MarkerArray, topics.MARKERS)
        # raw: commands arrive as CDR bytes, read through fixed layouts
        self.command_reader = LayoutReader(EffortCommand, COMMAND_FIELDS)
        for label in CONTROLLERS:  # the stack's controllers' commands, before any comes
            self.command_reader.learn(common.command_template(label))
        self.sub_command = self.create_subscription(
            EffortCommand, topics.EFFORT_COMMAND.name, self.on_effort_command,
            qos(topics.EFFORT_COMMAND), raw=True)
        self.watchdog = self.create_timer(min(0.05, v["resend_period"]), self.on_watchdog)
        self.status_timer = self.create_timer(v["status_period"], self.publish_status)
        self.tick_timer = None
        self.wait_for = self.parse_wait_for(v["wait_for_subscribers"])
        self.get_logger().info(
            f"{self.params.name}: {v['mode']} at {1 / v['control_period']:g} Hz, "
            f"slope {v['slope_deg']:g} deg, steps {v['steps'] or 'unlimited'}")
        if self.session.finished:  # e.g. a non-finite initial state
            self.end()

    def parse_wait_for(self, entries) -> list:
        return common.parse_wait_for(NAME, entries, (
            self.pub_state, self.pub_batch, self.pub_joints, self.pub_pose, self.pub_twist,
            self.pub_clock, self.pub_events, self.pub_status, self.pub_markers))

    # ------------------------------------------------------------------ publishing
    def state_message(self) -> BipedState:
        """The session's current state as a BipedState (stamp: its simulated time), with
        the torques held since the state before (none before the first period).

        The batch's copy of the state: /biped_state itself goes out as bytes
        (``state_encoded``), and this message is filled after that, off the
        controller's path. It is the next of a ring of reused ones
        (``self.ring``), filled in place: building a BipedState anew, with the setters'
        checks of every name and value, cost ~25 us a period. A message is reused only
        after the len(ring) - 1 states after it, by which time the batch that holds it
        has gone out (a batch holds at most state_batch)."""
        state = self.session.state
        msg = self.ring[self.ring_next]
        self.ring_next = (self.ring_next + 1) % len(self.ring)
        msg.seq = self.session.counters.states_published
        msg.stance_leg = int(state.stance)
        msg.position = array("d", state.q.tobytes())  # bytes: no per-value check
        msg.velocity = array("d", state.dq.tobytes())
        set_time(msg.header.stamp, stamp_ns(state.t))
        if self.held is not None:
            if not msg.effort_name:
                msg.effort_name = MOTOR_NAMES
            msg.effort = array("d", self.held[1].tobytes())
            set_time(msg.effort_stamp, self.held[0])
        return msg

    def state_encoded(self) -> tuple[bytes, int]:
        """The session's current state as /biped_state sends it, and its stamp (ns):
        the CDR bytes of ``self.wires`` (by whether torques are held: the first state
        holds none) with this state's numbers written in, the message ``state_message``
        builds without converting a message object."""
        state = self.session.state
        stamp = stamp_ns(state.t)
        held = self.held is not None
        sec, nanosec, seq, stance, position, velocity, effort, held_sec, held_nanosec = (
            self.wire_views[held])
        sec[0], nanosec[0] = divmod(stamp, 1_000_000_000)
        seq[0] = self.session.counters.states_published
        stance[0] = state.stance
        position[:] = state.q
        velocity[:] = state.dq
        if held:
            effort[:] = self.held[1]
            held_sec[0], held_nanosec[0] = divmod(self.held[0], 1_000_000_000)
        return self.wires[held].bytes(), stamp

    def publish_views(self, msg: BipedState):
        """The state ``msg`` as standard messages for tools: /joint_states (motor joints
        and torso, motor torques held up to it), /base_pose, /base_twist (the hip)."""
        state = self.session.state
        joints = JointState(name=self.joint_names)
        joints.position, joints.velocity, joints.effort = topics.joint_view(
            self.model.actuation, state.q, state.dq, self.session.held)
        joints.header.stamp, joints.header.frame_id = msg.header.stamp, topics.BASE_FRAME
        self.pub_joints.publish(joints)
        x, y = float(state.q[0]), float(state.q[1])
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = msg.header.stamp, topics.FIXED_FRAME
        pose.pose.position.x, pose.pose.position.z = x, y
        pose.pose.orientation.w = 1.0
        self.pub_pose.publish(pose)
        twist = TwistStamped()
        twist.header.stamp, twist.header.frame_id = msg.header.stamp, topics.BASE_FRAME
        twist.twist.linear.x, twist.twist.linear.z = float(state.dq[0]), float(state.dq[1])
        self.pub_twist.publish(twist)
        self.views_published += 1

    def publish_state(self, resend: bool = False, prepared: tuple | None = None):
        """Send the current state (``prepared``: (wire, stamp, message) made before), then
        what else a new state brings (the message for the batch, its standard views,
        /clock in lockstep, markers), off the controller's path."""
        if resend:
            self.session.counters.resends += 1
            self.last_send = time.monotonic()
            self.pub_state.publish(self.state_wire)
            return
        began = time.perf_counter()
        wire, stamp = self.state_encoded() if prepared is None else prepared[:2]
        began = self.spent.add("state_msg", began)
        self.state_wire, self.awaiting = wire, stamp
        self.pub_state.publish(wire)
        self.sent_wall = self.last_send = time.monotonic()
        if not self.lockstep:
            self.sent_at[self.awaiting] = self.sent_wall
            if len(self.sent_at) > 16:
                del self.sent_at[next(iter(self.sent_at))]
        began = self.spent.add("publish_state", began)
        msg = self.state_message() if prepared is None else prepared[2]
        self.session.counters.states_published += 1
        self.batch.append(msg)
        if len(self.batch) >= self.values["state_batch"]:
            self.publish_batch()
            began = self.spent.add("batch", began)
        state = self.session.state  # (each read checks its cache key: read it once)
        views = state.t - self.last_views_t >= self.values["views_period"] - 1e-9
        if views:
            self.last_views_t = state.t
            self.publish_views(msg)
            began = self.spent.add("views", began)
        if self.lockstep and state.t - self.last_clock_t >= self.values["clock_period"] - 1e-9:
            self.last_clock_t = state.t
            self.pub_clock.publish(Clock(clock=msg.header.stamp))
            self.clocks_published += 1
        if not views:  # a marker due with the views waits a period: one heavy tick less
            self.maybe_publish_markers(state)
        self.spent.add("clock_markers", began)

    def publish_batch(self):
        """The states sent since the last batch, as one /biped_state_batch (none: no
        message)."""
        if not self.batch:
            return
        msg = BipedStateBatch(first_seq=self.batch[0].seq, states=self.batch)
        msg.header = self.batch[-1].header
        self.pub_batch.publish(msg)
        self.batch = []
        self.batches_published += 1

    def maybe_publish_markers(self, state):
        period = self.values["marker_period"]
        if period <= 0 or state.t - self.last_marker_t < period - 1e-9:
            return
        self.last_marker_t = state.t
        parts = stick_points(self.model, state.q)
        if self.markers is None:
            self.markers = marker_array(list(parts), {k: len(v) for k, v in parts.items()})
        # Updated in place: building the five Markers anew made a marker tick ~1 ms long
        # in 1 kHz runs, and those ticks held up most of the deadlines still missed.
        stamp = to_time(stamp_ns(state.t))
        *links, ground = self.markers.markers
        for marker, pts in zip(links, parts.values(), strict=True):
            marker.header.stamp = stamp
            for point, (x, y) in zip(marker.points, pts.tolist(), strict=True):
                point.x, point.z = x, y
        ground.header.stamp = stamp
        x = float(state.q[0])
        ground.points[0].x, ground.points[1].x = x - 2.0, x + 2.0
        self.pub_markers.publish(self.markers)

    def publish_event(self, kind: str, step_index: int, stance: int, t: float, hip_x: float,
                      step_length=0.0, step_period=0.0, loss=0.0, detail=""):
        msg = GaitEvent(step_index=int(step_index), stance_leg=int(stance), event=kind,
                        hip_x=float(hip_x), step_length=float(step_length),
                        step_period=float(step_period), impact_energy_loss=float(loss),
                        detail=detail)
        msg.header.stamp = to_time(stamp_ns(t))
        msg.header.frame_id = topics.FIXED_FRAME
        self.pub_events.publish(msg)

    def publish_status(self):
        s = self.session
        s.counters.overruns = self.schedule.overruns
        msg = SimStatus(status=s.status, steps_completed=s.steps_completed,
                        sim_time=float(s.state.t - s.t0),
                        rejected_commands=s.counters.rejected,
                        missed_deadlines=s.counters.missed_deadlines,
                        detail=(s.detail + "; " if s.detail else "") + s.counters.detail()
                        + f" foreign_rejected={self.foreign_rejected}"
                        + f" clocks={self.clocks_published}"
                        + f" views={self.views_published}"
                        + f" batches={self.batches_published}"
                        + f" priority={self.applied_priority}"
                        + (f" startup_ms={round(1e3 * self.startup_s)}"
                           if math.isfinite(self.startup_s) else "")
                        + self.realtime_detail())
        msg.header.stamp = to_time(stamp_ns(s.state.t))
        self.pub_status.publish(msg)

    def realtime_detail(self) -> str:
        """The realtime figures of the status detail ("" in lockstep): the deadlines so
        far, and once the run has ended the late replies and the percentiles. Those sort
        every sample of the run (~1 ms at 6000 samples in a 1 kHz run), which made the
        tick after each periodic status late (misses every 0.5 s in realtime runs)."""
        if self.lockstep:
            return ""
        if self.phase != "ended":
            return f" deadlines={self.deadlines}"
        period = self.values["control_period"]
        jitter, reply = self.schedule.lateness, self.reply_latency
        return (f" deadlines={self.deadlines} "
                f"late_replies={reply.count_above(period)} "
                f"jitter_p50_us={jitter.percentile_us(50)} "
                f"jitter_p99_us={jitter.percentile_us(99)} "
                f"reply_p50_us={reply.percentile_us(50)} "
                f"reply_p99_us={reply.percentile_us(99)}")

    # ------------------------------------------------------------------ the run
    def start(self):
        self.phase = "running"
        self.startup_s = common.process_age()
        self.get_logger().info(f"starting the run: first state {self.startup_s:.2f} s after "
                               "this process started")
        self.publish_state()

    def step(self, tau: np.ndarray, stamp: int):
        """Hold ``tau`` (checked) from the state at ``stamp`` for one period; lockstep:
        publish the new state at once, realtime: keep it for the next tick."""
        s = self.session
        tau = s.clamp(tau)
        stance = s.sim.stance
        began = time.perf_counter()
        events = s.apply(tau)
        self.held = (stamp, tau)  # the next state carries them
        began = self.spent.add("simulation", began)
        if self.lockstep:
            self.publish_state()  # accounts its own parts
            began = time.perf_counter()
        else:
            self.next_msg = (*self.state_encoded(), self.state_message())
            began = self.spent.add("state_msg", began)
        for ev in events:
            self.publish_event(GaitEvent.EVENT_HEELSTRIKE, ev.step - 1, stance, ev.time,
                               ev.hip_x, ev.step_length, ev.step_period, ev.energy_loss)
            stance = ev.new_stance
        self.spent.add("events", began)
        if s.finished and self.lockstep:
            self.end()

    def end(self, status: str | None = None, detail: str = ""):
        """Publish the run's end (event, latched status) and stop spinning."""
        if self.phase == "ended":
            return
        s = self.session
        if status is not None:
            s.end(status, detail)
        self.phase = "ended"
        self.publish_batch()  # the last states, before the end event that closes the COT
        state = s.state
        kind = {DONE: GaitEvent.EVENT_DONE, CONTROLLER_TIMEOUT: GaitEvent.EVENT_TIMEOUT}.get(
            s.status, s.status)
        if s.status != INTERRUPTED:
            self.publish_event(kind, s.steps_completed, state.stance, state.t, state.q[0],
                               detail=s.detail)
        self.publish_status()
        self.exit_code = EXIT_OK if s.status in (DONE, INTERRUPTED) else EXIT_RUN_FAILED
        log = self.get_logger().info if self.exit_code == EXIT_OK else self.get_logger().error
        log(f"run ended: {s.status} ({s.detail}); {s.counters.detail()} "
            f"views={self.views_published} batches={self.batches_published} "
            f"rejected={s.counters.rejected} "
            f"missed_deadlines={s.counters.missed_deadlines}"
            + self.realtime_detail())
        self.get_logger().info("time per period (us): "
                               + self.spent.line(s.counters.commands_applied))
        self.finished = True

    def reject(self, reason: str, info: dict):
        self.session.counters.rejected += 1
        if not self.from_controller(info):
            self.foreign_rejected += 1
        self.get_logger().warning(f"rejected effort command: {reason}",
                                  throttle_duration_sec=1.0)

    def from_controller(self, info: dict) -> bool:
        """Whether the message of ``info`` (rclpy MessageInfo) came from a controller node:
        its publisher GID looked up among /effort_command's endpoints on the graph."""
        gid = (info.get("publisher_gid") or {}).get("data")
        if gid is None:
            return True  # no GID to check: not counted as foreign
        gid = bytes(gid)
        if gid not in self.publisher_kinds:
            for e in self.get_publishers_info_by_topic(topics.EFFORT_COMMAND.name):
                if e.node_name != UNKNOWN_NODE_NAME:  # the name arrives after the endpoint
                    self.publisher_kinds[bytes(e.endpoint_gid)] = (
                        e.node_name in CONTROLLERS.values() and e.node_namespace == "/")
        # Not (yet) named on the graph: given the benefit of the doubt; the launcher's
        # graph check names foreign publishers anyway.
        return self.publisher_kinds.get(gid, True)

    # ------------------------------------------------------------------ callbacks
    def on_effort_command(self, data: bytes | EffortCommand, info: dict):
        """A command (CDR bytes from the subscription, or an EffortCommand)."""
        if self.phase != "running":
            return
        began = time.perf_counter()
        layout, msg = self.command_reader.read(data)
        if layout is not None:
            sec, nanosec = LayoutReader.stamp(layout, data)
            stamp = sec * 1_000_000_000 + nanosec
            names, efforts = layout.template.name, layout.read(data, "effort")
        else:
            stamp, names, efforts = from_time(msg.header.stamp), msg.name, msg.effort
        if stamp in self.answered:
            self.session.counters.duplicates += 1
            return
        sent = self.sent_at.pop(stamp, None)
        if sent is not None and self.first_reply:  # the first one waited for discovery
            self.reply_latency.add(time.monotonic() - sent)
        try:
            if self.lockstep and stamp != self.awaiting:
                raise CommandRejected(f"stamp {stamp} ns answers no current state "
                                      f"(waiting for {self.awaiting} ns)")
            if not self.lockstep and (stamp > self.awaiting or stamp <= self.held_stamp):
                raise CommandRejected(f"stamp {stamp} ns is stale or unknown")
            tau = check_command(names, efforts)
        except CommandRejected as err:
            self.reject(str(err), info)
            return
        self.last_valid_wall = time.monotonic()
        self.answered.append(stamp)
        self.spent.add("take_command", began)
        if self.lockstep:
            self.first_reply = True
            self.step(tau, stamp)
            return
        if not self.first_reply:  # the first command starts the clock
            self.first_reply = True
            self.schedule.start()
            self.tick_timer = common.steady_timer(self, self.values["control_period"],
                                                  self.on_tick)
        self.held_stamp = stamp
        if stamp == self.awaiting and self.next_msg is None:
            self.step(tau, stamp)  # integrated now, published at the next tick
        else:  # an older state's: the newest command, held if the next one is late
            self.pending = (stamp, tau)

    def on_tick(self):
        """Realtime: publish the state due now (see the module docstring)."""
        if self.phase != "running":
            return
        self.schedule.tick()
        self.deadlines += 1  # the previous state's: the last state has none
        if self.next_msg is None:
            common.take_queued(self.sub_command, self.on_effort_command)
        if self.next_msg is None:  # its command did not come in time
            self.session.counters.missed_deadlines += 1
            tau = self.pending[1] if self.pending is not None else self.session.held
            self.step(tau, self.awaiting)
        self.pending = None
        prepared, self.next_msg = self.next_msg, None
        self.publish_state(prepared=prepared)
        if self.session.finished:
            self.end()

    def on_watchdog(self):
        now = time.monotonic()
        v = self.values
        if self.phase == "discovery":
            if self.subscribers_ready():
                self.start()
            elif now - self.started_wall > v["startup_timeout"]:
                self.end(CONTROLLER_TIMEOUT, f"subscribers not there within "
                         f"{v['startup_timeout']:g} s")
            return
        if self.phase != "running":
            return
        if not self.first_reply:
            if now - self.sent_wall > v["startup_timeout"]:
                self.end(CONTROLLER_TIMEOUT, f"no effort command within startup_timeout "
                         f"{v['startup_timeout']:g} s")
            elif now - self.last_send >= v["resend_period"]:
                self.publish_state(resend=True)
            return
        since = now - (self.sent_wall if self.lockstep else self.last_valid_wall)
        if self.lockstep:
            since = now - max(self.sent_wall, self.last_valid_wall)
        if since > v["command_timeout"]:
            self.end(CONTROLLER_TIMEOUT, f"no valid effort command for {since:.2f} s "
                     f"(command_timeout {v['command_timeout']:g} s)")

    def subscribers_ready(self) -> bool:
        return common.subscribers_ready(self.wait_for)

    # ------------------------------------------------------------------ shutdown
    def close(self, reason: str, spin=None):
        if self.phase != "ended":
            self.end(INTERRUPTED, f"stopped by {reason}")
        # Reliable data go out at once, but a sample a reader has not acknowledged dies
        # with this process: the last joint-state views went missing from recordings in
        # CI (7 of 246) when biped_sim exited right after sending them. Wait for the
        # acknowledgements, within a bounded moment, the status first: readers answer a
        # writer's heartbeat (every 0.1 s with rosenv's Fast DDS profile, every 3 s by
        # Fast DDS's default, which a node started without that profile still has).
        # Not /biped_state: its one reader is the controller, which needs no state after
        # the run's end, and a killed controller would hold this wait to ACK_WAIT_S
        # (its reader lives on in the graph until its lease expires); the recorder and
        # the monitor have every state in /biped_state_batch.
        deadline = time.monotonic() + ACK_WAIT_S
        for pub in (self.pub_status, self.pub_batch, self.pub_joints, self.pub_pose,
                    self.pub_twist, self.pub_events, self.pub_markers, self.pub_clock):
            left = deadline - time.monotonic()
            if left <= 0:
                break
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


#: How long biped_sim waits at its end for readers to acknowledge its last messages (s).
ACK_WAIT_S = 3.0


def main(args=None) -> int:
    return common.run(BipedSim, NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
