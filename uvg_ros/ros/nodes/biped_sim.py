"""biped_sim: the hybrid simulator as a ROS 2 node (``uvg_ros.sim.session.SimSession``).

Publishes the state on ``/biped_state`` (the control loop's full state, with the torques
held over the period that led to it, after limits) and, right after it, as standard
messages on ``/joint_states``, ``/base_pose`` and ``/base_twist`` (see
``uvg_ros.ros.topics`` for the convention), sim time on ``/clock``, ``/gait_events``
(each heelstrike and the run's end), ``/sim_status`` (periodic, and
latched at the end) and ``/biped_markers``; applies ``/effort_command`` (zero-order hold
for one control period).

The loop's rules (modes ``lockstep`` and ``realtime``, deadlines, re-sends, timeouts,
what is counted) are ``uvg_ros.ros.graph.loop_protocol``, which has no ROS in it: this
node turns bytes into its calls and its verdicts into messages.

The hot path is one message each way per period: /biped_state out, to the controller
alone, the command back. Both go as CDR bytes with only their numbers written or read
(``uvg_ros.ros.fixed_layout``; the controller's side in ``controller_node``): converting
message objects, strings and all, on both sides held lockstep at ~0.5 of the bare
ping-pong. The torques actually held ride in /biped_state (``effort``: from the previous
state to this one). The COT monitor and the recorder take every state from
``/biped_state_batch`` instead: the states of ``state_batch`` periods in one message
(and the rest at the run's end, before its end event), since each reader of a message
costs the publisher and the reader a DDS send and take. The other messages of a period
(the standard views, /gait_events, /clock, markers) go out after the state, off the
path the controller waits on; a re-sent state is /biped_state alone. The views come
every ``views_period`` s of sim time (default 0.02 s, 50 Hz): three more messages with
every 1 kHz state would cost the lockstep loop 15-25 % of its rate on a 2-core machine.
Markers come every ``marker_period`` s, a period later when they fall on a state with
views, so that no tick carries both. Where the node's time goes per period (simulation
step, building and publishing messages, taking commands) is logged when the run ends
(``time per period``).

Commands with the wrong length, wrong joint names, non-finite values, or a stamp that
answers no current state are rejected: counted, logged, never applied. A rejected
command from a publisher that is not a controller node of the run (its endpoint looked
up on the graph by the message's publisher GID) also counts in
``SimStatus.foreign_rejected``: ``uvg-ros run`` fails on those. Torques beyond
``torque_limits`` are clamped and counted.

Exit status: 0 when the run is done (or stopped by a signal), 2 when it ended in a
failure mode or a controller timeout, 1 on a parameter error.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from uvg_ros_msgs.msg import (
    BipedState,
    BipedStateBatch,
    EffortCommand,
    FootContacts,
    GaitEvent,
    ModeChange,
    SimStatus,
)
from visualization_msgs.msg import MarkerArray

from uvg_ros.estimation.sensors import Sensors
from uvg_ros.model import params as biped_params
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.urdf import urdf_text
from uvg_ros.ros import sensor_wire, topics
from uvg_ros.ros.graph.loop_protocol import DISCOVERY, ENDED, LoopProtocol, LoopSettings
from uvg_ros.ros.graph.sim_start import initial_state, sim_config
from uvg_ros.ros.graph.support_session import standing_session
from uvg_ros.ros.node_params import BIPED_SIM, CONTROLLERS
from uvg_ros.ros.node_settings import sensor_settings_from
from uvg_ros.ros.nodes import common, parameters, process, wire
from uvg_ros.ros.nodes.common import (
    EXIT_OK,
    EXIT_RUN_FAILED,
    UNKNOWN_NODE_NAME,
    from_time,
    publisher,
    qos,
    to_time,
)
from uvg_ros.ros.nodes.parameters import declare
from uvg_ros.ros.nodes.sim_messages import StateMessages
from uvg_ros.ros.nodes.wire import COMMAND_FIELDS, LayoutReader
from uvg_ros.sim.session import CONTROLLER_TIMEOUT, DONE, INTERRUPTED, SimSession, stamp_ns

NAME = "biped_sim"
#: How long biped_sim waits at its end for readers to acknowledge its last messages (s).
ACK_WAIT_S = 3.0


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


def loop_settings(values: dict) -> LoopSettings:
    return LoopSettings(lockstep=values["mode"] == "lockstep",
                        control_period=values["control_period"],
                        startup_timeout=values["startup_timeout"],
                        command_timeout=values["command_timeout"],
                        resend_period=values["resend_period"])


class BipedSim(Node):
    NAME = NAME

    def __init__(self):
        super().__init__(NAME)
        v = self.values = declare(self, BIPED_SIM)
        self.params = biped_params.load(parameters.data_file(NAME, v["biped_file"], "biped_file"))
        log = self.get_logger().info
        log(f"building the model of {self.params.name} (a first run generates and compiles "
            "its C code)")
        self.model = BipedModel(self.params)
        if v["initiation_plan"]:  # standing in double support (graph.support_session)
            self.session = standing_session(
                self.model, v, *(parameters.data_file(NAME, v[name], name)
                                 for name in ("initiation_plan", "stopping_plan")),
                sim_config(v["integrator"]))
        else:
            q0, dq0, stance = initial_state(v, self.params, self.model, log)
            self.session = SimSession(self.model, math.radians(v["slope_deg"]),
                                      v["control_period"], q0, dq0, stance, steps=v["steps"],
                                      max_time=v["max_time"],
                                      limits=np.array(v["torque_limits"]),
                                      config=sim_config(v["integrator"]))
        self.protocol = LoopProtocol(loop_settings(v), self.session.counters)
        self.lockstep = self.protocol.lockstep
        # read by process.run, which applies it to the process and sets ``applied_priority``
        self.realtime_priority = 0 if self.lockstep else v["realtime_priority"]
        self.sched_slice_us = v["sched_slice_us"]  # process.run: without SCHED_FIFO
        self.applied_priority = 0
        self.finished = False
        self.exit_code = EXIT_OK
        self.state_wire: bytes | None = None  # the awaited state as sent
        self.held: tuple | None = None    # (stamp ns, tau): torques held from that state on
        self.publisher_kinds: dict[bytes, bool] = {}  # command publisher GID -> a controller?
        self.last_marker_t = self.last_clock_t = self.last_views_t = -math.inf
        self.published = {"clocks": 0, "views": 0, "batches": 0}
        self.startup_s = math.nan         # process start -> first state sent
        # realtime: the next state, integrated, due at the tick: (wire, stamp ns, message)
        self.next_msg: tuple | None = None
        self.spent = Spent()
        self.messages = StateMessages(self.model, v["state_batch"] + 1)
        self.batch: list[BipedState] = []  # states sent since the last batch
        self.hardware = v["profile"] == "hardware"
        self.sensors = Sensors(self.model, sensor_settings_from(v)) if self.hardware else None
        self._create_endpoints()
        self.get_logger().info(
            f"{self.params.name}: {v['mode']} at {1 / v['control_period']:g} Hz, "
            f"slope {v['slope_deg']:g} deg, steps {v['steps'] or 'unlimited'}")
        if self.session.finished:  # e.g. a non-finite initial state
            self.end()

    def _create_endpoints(self):
        v = self.values
        if self.hardware:  # a robot's sensors instead of the state (the estimator's job)
            self.sensor_pubs = tuple(publisher(self, msg_type, topic) for msg_type, topic in
                                     zip((JointState, Imu, FootContacts), topics.SENSORS,
                                         strict=True))
            self.state_pubs = self.sensor_pubs
        else:
            self.pub_state = publisher(self, BipedState, topics.BIPED_STATE)
            self.state_pubs = (self.pub_state,)
        # every state once more, in batches, for the bookkeeping (COT monitor, recorder)
        self.pub_batch = publisher(self, BipedStateBatch, topics.BIPED_STATE_BATCH)
        self.pub_joints = publisher(self, JointState, topics.JOINT_STATES)
        self.pub_pose = publisher(self, PoseStamped, topics.BASE_POSE)
        self.pub_twist = publisher(self, TwistStamped, topics.BASE_TWIST)
        self.pub_clock = publisher(self, Clock, topics.CLOCK)
        self.pub_events = publisher(self, GaitEvent, topics.GAIT_EVENTS)
        self.pub_status = publisher(self, SimStatus, topics.SIM_STATUS)
        self.pub_markers = publisher(self, MarkerArray, topics.MARKERS)
        self.pub_tf = publisher(self, TFMessage, topics.TF)
        self.pub_description = publisher(self, String, topics.ROBOT_DESCRIPTION)
        # once: latched, so whoever comes later (the recorder, a viewer) gets it too
        self.pub_description.publish(String(data=urdf_text(self.params)))
        # raw: commands arrive as CDR bytes, read through fixed layouts
        self.command_reader = LayoutReader(EffortCommand, COMMAND_FIELDS)
        for label in CONTROLLERS:  # the stack's controllers' commands, before any comes
            self.command_reader.learn(wire.command_template(label))
        self.sub_command = self.create_subscription(
            EffortCommand, topics.EFFORT_COMMAND.name, self.on_effort_command,
            qos(topics.EFFORT_COMMAND), raw=True)
        if v["initiation_plan"]:  # a run from rest ends when the mode manager says at rest
            self.create_subscription(ModeChange, topics.MODE_CHANGE.name, self.on_mode_change,
                                     qos(topics.MODE_CHANGE))
        self.watchdog = self.create_timer(min(0.05, v["resend_period"]), self.on_watchdog)
        self.status_timer = self.create_timer(v["status_period"], self.publish_status)
        self.tick_timer = None
        self.wait_for = parameters.parse_wait_for(NAME, v["wait_for_subscribers"], (
            *self.state_pubs, self.pub_batch, self.pub_joints, self.pub_pose, self.pub_twist,
            self.pub_clock, self.pub_events, self.pub_status, self.pub_markers, self.pub_tf,
            self.pub_description))

    # ------------------------------------------------------------------ publishing
    def _seq(self) -> int:
        return self.session.counters.states_published

    def publish_state(self, prepared: tuple | None = None):
        """Send the current state (``prepared``: (wire, stamp, message) made before), then
        what else a new state brings (the message for the batch, its standard views,
        /clock in lockstep, markers), off the controller's path."""
        began = time.perf_counter()
        state = self.session.state  # (each read checks its cache key: read it once)
        if prepared is None:
            wire, stamp = self.messages.encoded(state, self._seq(), self.held)
        else:
            wire, stamp = prepared[:2]
        began = self.spent.add("state_msg", began)
        if self.hardware:  # what the sensors read of this state, stamped as the state
            reading = self.sensors.read(state.t, state.q, state.dq, state.stance)
            wire = sensor_wire.messages(reading, to_time(stamp))
            for pub, msg in zip(self.sensor_pubs, wire, strict=True):
                pub.publish(msg)
        else:
            self.pub_state.publish(wire)
        self.state_wire = wire
        seq = self._seq()
        self.protocol.state_sent(stamp)
        began = self.spent.add("publish_state", began)
        msg = self.messages.message(state, seq, self.held) if prepared is None else prepared[2]
        self.batch.append(msg)
        if len(self.batch) >= self.values["state_batch"]:
            self.publish_batch()
            began = self.spent.add("batch", began)
        views = state.t - self.last_views_t >= self.values["views_period"] - 1e-9
        if views:
            self.last_views_t = state.t
            for pub, view in zip((self.pub_joints, self.pub_pose, self.pub_twist),
                                 self.messages.views(state, msg.header.stamp,
                                                     self.session.held), strict=True):
                pub.publish(view)
            self.pub_tf.publish(self.messages.frames(state, msg.header.stamp))
            self.published["views"] += 1
            began = self.spent.add("views", began)
        if self.lockstep and state.t - self.last_clock_t >= self.values["clock_period"] - 1e-9:
            self.last_clock_t = state.t
            self.pub_clock.publish(Clock(clock=msg.header.stamp))
            self.published["clocks"] += 1
        if not views:  # a marker due with the views waits a period: one heavy tick less
            self.maybe_publish_markers(state)
        self.spent.add("clock_markers", began)

    def resend_state(self):
        self.protocol.state_resent()
        if self.hardware:
            for pub, msg in zip(self.sensor_pubs, self.state_wire, strict=True):
                pub.publish(msg)
        else:
            self.pub_state.publish(self.state_wire)

    def publish_batch(self):
        """The states sent since the last batch, as one /biped_state_batch (none: no
        message)."""
        if not self.batch:
            return
        msg = BipedStateBatch(first_seq=self.batch[0].seq, states=self.batch)
        msg.header = self.batch[-1].header
        self.pub_batch.publish(msg)
        self.batch = []
        self.published["batches"] += 1

    def maybe_publish_markers(self, state):
        period = self.values["marker_period"]
        if period <= 0 or state.t - self.last_marker_t < period - 1e-9:
            return
        self.last_marker_t = state.t
        self.pub_markers.publish(self.messages.markers(state))

    def publish_event(self, kind: str, step_index: int, stance: int, t: float, hip_x: float,
                      step_length=0.0, step_period=0.0, loss=0.0, detail=""):
        msg = GaitEvent(step_index=int(step_index), stance_leg=int(stance), event=kind,
                        hip_x=float(hip_x), step_length=float(step_length),
                        step_period=float(step_period), impact_energy_loss=float(loss),
                        detail=detail)
        msg.header.stamp = to_time(stamp_ns(t))
        msg.header.frame_id = topics.FIXED_FRAME
        self.pub_events.publish(msg)

    def status_message(self) -> SimStatus:
        """The run's status: the session's outcome and every count, typed."""
        s, p = self.session, self.protocol
        c = s.counters
        rt = p.realtime_figures()
        msg = SimStatus(
            status=s.status, steps_completed=s.steps_completed,
            sim_time=float(s.state.t - s.t0), rejected_commands=c.rejected,
            missed_deadlines=c.missed_deadlines, detail=s.detail,
            states_published=c.states_published, resends=c.resends,
            commands_applied=c.commands_applied, clamped_commands=c.clamped,
            duplicate_commands=c.duplicates, foreign_rejected=p.foreign_rejected,
            overruns=c.overruns, clocks_published=self.published["clocks"],
            views_published=self.published["views"],
            batches_published=self.published["batches"],
            realtime_priority=self.applied_priority,
            startup_s=float(self.startup_s), realtime=not self.lockstep,
            run_started=p.phase != DISCOVERY,
            deadlines=rt.deadlines, late_replies=rt.late_replies,
            jitter_p50_us=rt.jitter_p50_us, jitter_p99_us=rt.jitter_p99_us,
            reply_p50_us=rt.reply_p50_us, reply_p99_us=rt.reply_p99_us)
        msg.header.stamp = to_time(stamp_ns(s.state.t))
        return msg

    def publish_status(self):
        self.pub_status.publish(self.status_message())

    # ------------------------------------------------------------------ the run
    def start(self):
        self.protocol.start()
        self.startup_s = common.process_age()
        self.get_logger().info(f"starting the run: first state {self.startup_s:.2f} s after "
                               "this process started")
        self.publish_state()
        self.publish_status()  # run_started: what uvg-ros run waits for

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
            state, seq = s.state, self._seq()
            self.next_msg = (*self.messages.encoded(state, seq, self.held),
                             self.messages.message(state, seq, self.held))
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
        if self.protocol.phase == ENDED:
            return
        s = self.session
        if status is not None:
            s.end(status, detail)
        self.protocol.end()
        self.publish_batch()  # the last states, before the end event that closes the COT
        state = s.state
        kind = {DONE: GaitEvent.EVENT_DONE, CONTROLLER_TIMEOUT: GaitEvent.EVENT_TIMEOUT}.get(
            s.status, s.status)
        if s.status != INTERRUPTED:
            self.publish_event(kind, s.steps_completed, state.stance, state.t, state.q[0],
                               detail=s.detail)
        msg = self.status_message()
        self.pub_status.publish(msg)
        self.exit_code = EXIT_OK if s.status in (DONE, INTERRUPTED) else EXIT_RUN_FAILED
        log = self.get_logger().info if self.exit_code == EXIT_OK else self.get_logger().error
        log(f"run ended: {s.status} ({s.detail}); {status_line(msg)}")
        self.get_logger().info("time per period (us): "
                               + self.spent.line(s.counters.commands_applied))
        self.finished = True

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
        if not self.protocol.running:
            return
        began = time.perf_counter()
        layout, msg = self.command_reader.read(data)
        if layout is not None:
            sec, nanosec = LayoutReader.stamp(layout, data)
            stamp = sec * 1_000_000_000 + nanosec
            names, efforts = layout.template.name, layout.read(data, "effort")
        else:
            stamp, names, efforts = from_time(msg.header.stamp), msg.name, msg.effort
        verdict = self.protocol.command(stamp, names, efforts,
                                        lambda: self.from_controller(info))
        if verdict.action == "reject":
            self.get_logger().warning(f"rejected effort command: {verdict.reason}",
                                      throttle_duration_sec=1.0)
            return
        if verdict.action in ("ignore", "duplicate"):
            return
        self.spent.add("take_command", began)
        if verdict.start_clock:  # realtime: the first command starts the ticks
            self.tick_timer = common.steady_timer(self, self.values["control_period"],
                                                  self.on_tick)
        if verdict.action == "apply":
            self.step(verdict.tau, verdict.stamp)

    def on_mode_change(self, msg: ModeChange):
        """From rest: the session follows the mode (its resting contacts); standing
        again after stopping ends the run, done."""
        if msg.refused:
            return
        self.session.mode(msg.mode, from_time(msg.header.stamp) * 1e-9)
        if self.protocol.running and msg.mode == ModeChange.MODE_STANDING and \
                msg.previous_mode == ModeChange.MODE_STOPPING and not msg.refused:
            self.end(DONE, f"at rest after {self.session.steps_completed} steps")

    def on_tick(self):
        """Realtime: publish the state due now (``LoopProtocol.tick``)."""
        verdict = self.protocol.tick(
            lambda: common.take_queued(self.sub_command, self.on_effort_command))
        if not verdict.run:
            return
        if verdict.missed:  # its command did not come in time: hold the newest one
            tau = verdict.tau if verdict.tau is not None else self.session.held
            self.step(tau, verdict.stamp)
        prepared, self.next_msg = self.next_msg, None
        self.publish_state(prepared=prepared)
        if self.session.finished:
            self.end()

    def on_watchdog(self):
        verdict = self.protocol.watchdog(lambda: parameters.subscribers_ready(self.wait_for))
        if verdict.action == "start":
            self.start()
        elif verdict.action == "resend":
            self.resend_state()
        elif verdict.action == "end":
            self.end(CONTROLLER_TIMEOUT, verdict.detail)

    # ------------------------------------------------------------------ shutdown
    def close(self, reason: str, spin=None):
        if self.protocol.phase != ENDED:
            self.end(INTERRUPTED, f"stopped by {reason}")
        # Reliable data go out at once, but a sample a reader has not acknowledged dies
        # with this process: wait for the acknowledgements, within a bounded moment, the
        # status first. Readers answer a writer's heartbeat (every 0.1 s with rosenv's
        # Fast DDS profile, every 3 s by Fast DDS's default). Not /biped_state: its one
        # reader is the controller, which needs no state after the run's end, and a
        # killed controller would hold this wait to ACK_WAIT_S (its reader lives on in
        # the graph until its lease expires); the recorder and the monitor have every
        # state in /biped_state_batch.
        deadline = time.monotonic() + ACK_WAIT_S
        for pub in (self.pub_status, self.pub_batch, self.pub_joints, self.pub_pose,
                    self.pub_twist, self.pub_events, self.pub_markers, self.pub_clock):
            left = deadline - time.monotonic()
            if left <= 0:
                break
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def status_line(msg: SimStatus) -> str:
    """The counts of a SimStatus in one line, for the log."""
    line = (f"states={msg.states_published} applied={msg.commands_applied} "
            f"clamped={msg.clamped_commands} duplicates={msg.duplicate_commands} "
            f"resends={msg.resends} rejected={msg.rejected_commands} "
            f"views={msg.views_published} batches={msg.batches_published} "
            f"missed_deadlines={msg.missed_deadlines}")
    if msg.realtime:
        line += (f" deadlines={msg.deadlines} overruns={msg.overruns} "
                 f"late_replies={msg.late_replies} jitter_p50_us={msg.jitter_p50_us} "
                 f"jitter_p99_us={msg.jitter_p99_us} reply_p50_us={msg.reply_p50_us} "
                 f"reply_p99_us={msg.reply_p99_us}")
    return line


def main(args=None) -> int:
    return process.run(BipedSim, NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
