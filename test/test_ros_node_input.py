"""Nodes fed malformed input: a biped state with wrong names, wrong array lengths, a
non-finite value or no stance leg, an applied torque with wrong names or a NaN; and the
simulator left without a controller (startup_timeout).

The controller node (the graph tests' stand-in: ``ControllerNode`` around the library's
UVG law for the compass gait) and the COT monitor run in this process with their
publishers replaced by lists, so every message they would send is seen; each malformed
input must leave no message (never a non-finite torque or COT), be counted, and be
logged with the reason. The simulator runs as a real process.
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager

import numpy as np
import pytest
import rclpy
from graph_support import (
    COMPASS,
    PERIOD,
    Graph,
    StandInController,
    as_received,
    compass_scenario,
    write_params,
)
from rclpy.serialization import serialize_message
from uvg_ros_msgs.msg import BipedState, GaitEvent

from uvg_ros.model.names import MOTOR_NAMES, coordinate_names
from uvg_ros.ros.nodes import recorder
from uvg_ros.ros.nodes.cot_monitor import CotMonitor


@pytest.fixture
def ros(domain_id):
    rclpy.init(domain_id=domain_id, args=["--ros-args", "-p", f"biped_file:={COMPASS}"])
    yield
    rclpy.try_shutdown()


class Sent(list):
    """Stands in for a publisher of ``msg_type``: keeps what is published (as
    received)."""

    def __init__(self, msg_type=None):
        super().__init__()
        self.msg_type = msg_type

    def publish(self, msg):
        self.append(as_received(msg, self.msg_type))


class Log:
    """Stands in for a node's logger: keeps the error lines."""

    def __init__(self):
        self.errors: list[str] = []

    def error(self, text, **_):
        self.errors.append(text)

    def info(self, text, **_):
        pass

    warning = info


@contextmanager
def captured(node, publisher: str):
    """``node`` with its publisher attribute ``publisher`` and its logger replaced by a
    ``Sent`` and a ``Log`` (yielded); the node is destroyed at the end."""
    sent, log = Sent(getattr(node, publisher).msg_type), Log()
    setattr(node, publisher, sent)
    node.get_logger = lambda: log
    try:
        yield sent, log
    finally:
        node.destroy_node()


def state_message(sec: int, **change) -> BipedState:
    """The compass scenario's initial state as biped_sim sends it, stamped ``sec``;
    ``change`` replaces fields (name, position, velocity, stance_leg)."""
    model, q0, dq0, stance = compass_scenario()
    msg = BipedState(name=list(coordinate_names(model.n)), position=[*map(float, q0)],
                     velocity=[*map(float, dq0)], stance_leg=stance)
    for key, value in change.items():
        setattr(msg, key, value)
    msg.header.stamp.sec = sec
    return msg


def good_names():
    return list(state_message(0).name)


BAD_STATES = [
    ("a name wrong", dict(name=good_names()[:-1] + ["leg2_ankle"]),
     "biped state lacks ['leg2_knee']"),
    ("positions short", dict(position=[0.0] * 5),
     "biped state has 6 names but 5 positions and 6 velocities"),
    ("velocities long", dict(velocity=[0.0] * 7),
     "biped state has 6 names but 6 positions and 7 velocities"),
    ("NaN angle", dict(position=[0.0, 1.0, math.nan, 0.0, -0.2, 0.0]),
     "biped state holds non-finite values: leg1_hip position nan"),
    ("infinite rate", dict(velocity=[0.0, 0.0, 0.0, 0.0, math.inf, 0.0]),
     "biped state holds non-finite values: leg2_hip velocity inf"),
    ("no stance leg", dict(stance_leg=0), "stance_leg 0 is not 1 or 2"),
    ("stance leg 3", dict(stance_leg=3), "stance_leg 3 is not 1 or 2"),
]


@pytest.mark.parametrize("received", ["message", "cdr"])
@pytest.mark.parametrize("case, change, reason", BAD_STATES, ids=[c[0] for c in BAD_STATES])
def test_the_controller_node_answers_no_malformed_state(ros, case, change, reason, received):
    """As a message object and as the CDR bytes its raw subscription gets (the good
    state first teaches the reader its layout, so a bad one of the same shape takes the
    fast path: NaN, inf, stance leg)."""
    def feed(msg):
        node.on_state(serialize_message(msg) if received == "cdr" else msg)

    node = StandInController()
    with captured(node, "pub_command") as (sent, log):
        feed(state_message(1))  # a good state first: names cached
        feed(state_message(2, **change))
        feed(state_message(3))  # and the node still answers the next one
        assert [m.header.stamp.sec for m in sent] == [1, 3]
        assert all(np.all(np.isfinite(m.effort)) for m in node.pub_command)
        assert (node.answered, node.failures) == (2, 1)
        assert log.errors == [f"no command for this state: {reason}"]


def test_a_controller_that_fell_behind_answers_the_newest_state_only(ros):
    """Five states arrive while the controller is busy (not spinning): it answers the
    newest and none of the ones the simulator has left behind (whose torques the
    simulator would hold)."""
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor

    from uvg_ros.ros import topics
    from uvg_ros.ros.nodes.common import publisher

    node, sim = StandInController(), rclpy.create_node("stand_in_sim")
    with captured(node, "pub_command") as (sent, _):
        states = publisher(sim, BipedState, topics.BIPED_STATE)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        deadline = time.monotonic() + 10.0
        while states.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.01)  # discovery
        for sec in range(1, 6):
            states.publish(state_message(sec))
        states.wait_for_all_acked(Duration(seconds=5.0))
        while not sent and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        for _ in range(5):
            executor.spin_once(timeout_sec=0.05)  # would take any older state still queued
        assert [m.header.stamp.sec for m in sent] == [5]
        executor.shutdown()
    sim.destroy_node()


@pytest.mark.parametrize("case, change, reason", BAD_STATES, ids=[c[0] for c in BAD_STATES])
def test_the_cot_monitor_ignores_a_malformed_state(ros, case, change, reason):
    node = CotMonitor()
    with captured(node, "pub") as (sent, log):
        node.on_state(state_message(1, **change))
        assert node.stream.samples == 0 and node.stream._states == []
        assert node.rejected == 1 and log.errors == [f"ignoring a biped state: {reason}"]


BAD_TORQUES = [
    ("wrong names", ["a", "b", "c", "d"], [0.0] * 4,
     "joint names ['a', 'b', 'c', 'd'] are not ['leg1_hip', 'leg1_knee', 'leg2_hip', "
     "'leg2_knee']"),
    ("too few", list(MOTOR_NAMES)[:3], [0.0] * 3, "need 4 names and efforts (got 3 names, "
     "3 efforts)"),
    ("NaN", list(MOTOR_NAMES), [0.0, math.nan, 0.0, 0.0],
     "non-finite effort in [0.0, nan, 0.0, 0.0]"),
]


@pytest.mark.parametrize("case, names, efforts, reason", BAD_TORQUES,
                         ids=[c[0] for c in BAD_TORQUES])
def test_the_cot_monitor_publishes_no_cot_of_a_malformed_torque(ros, case, names, efforts,
                                                                 reason):
    """Two samples a period apart, a heelstrike and the run's end close a step: the first sample's
    torques are malformed, so that sample is left out (counted lost, as a torque that
    never came) and the step's report is finite."""
    node = CotMonitor()
    with captured(node, "pub") as (sent, log):
        first, second, third = state_message(0), state_message(0), state_message(0)
        second.header.stamp.nanosec = int(PERIOD * 1e9)
        third.header.stamp.nanosec = int(2 * PERIOD * 1e9)
        # each state carries the torques held from the one before
        second.effort_name, second.effort = names, efforts
        second.effort_stamp = first.header.stamp
        third.effort_name, third.effort = list(MOTOR_NAMES), [1.0] * 4
        third.effort_stamp = second.header.stamp
        for msg in (first, second, third):
            node.on_state(msg)
        strike = GaitEvent(event=GaitEvent.EVENT_HEELSTRIKE, step_index=0, hip_x=0.3,
                           step_period=PERIOD)
        strike.header.stamp = second.header.stamp
        node.on_gait_event(strike)
        done = GaitEvent(event=GaitEvent.EVENT_DONE)  # the run ends there: the step closes
        done.header.stamp = second.header.stamp
        node.on_gait_event(done)
        assert [r.step_index for r in sent] == [0]
        assert all(math.isfinite(x) for x in (sent[0].cumulative_cot,
                                               sent[0].cumulative_energy))
        assert (node.stream.samples, node.stream.lost, node.rejected) == (1, 1, 1)
        assert log.errors == [f"ignoring the torques of a biped state: {reason}"]


# ------------------------------------------------------------- no controller at all
def _simulator_alone(tmp_path, domain_id, **params) -> str:
    """The log of biped_sim run with no other node; asserts it exited with code 2."""
    _, q0, dq0, stance = compass_scenario()
    params_file = write_params(tmp_path / "alone.yaml", COMPASS, q0, dq0, stance,
                               tmp_path / "unused.mcap", startup_timeout=1.0, **params)
    graph = Graph(tmp_path, domain_id)
    try:
        graph.node("biped_sim", params_file)
        assert graph.wait("biped_sim") == 2
    finally:
        graph.close()
    return graph.log("biped_sim")


def test_the_simulator_alone_ends_in_controller_timeout(tmp_path, domain_id):
    log = _simulator_alone(tmp_path, domain_id, resend_period=0.2)
    assert ("run ended: controller_timeout (no effort command within startup_timeout 1 s)"
            in log), log
    # It re-sent its first state while it waited (>= 4 re-sends in 1 s at 0.2 s).
    assert "states=1 applied=0" in log


def test_the_simulator_without_its_subscribers_ends_in_controller_timeout(tmp_path,
                                                                           domain_id):
    log = _simulator_alone(tmp_path, domain_id, wait_for_subscribers=["/biped_state=1"])
    assert "run ended: controller_timeout (subscribers not there within 1 s)" in log, log
    assert "starting the run" not in log and "states=0 applied=0" in log


# ------------------------------------------------------------------ the recorder's stop
class FakeClock:
    """A wall clock that a spin of ``t`` s advances by ``t`` (no real waiting)."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


@pytest.mark.parametrize(("alive", "quiet"), [(1, recorder.QUIET_S), (0, recorder.QUIET_ALONE_S)])
def test_the_recorder_takes_its_queue_until_a_quiet_spell(alive, quiet):
    """Messages keep coming for 0.5 s after the stop; then it waits QUIET_S while a
    publisher is left, QUIET_ALONE_S once none is (they are gone: all they sent is here)."""
    clock, received = FakeClock(), [0]

    def spin(timeout):
        clock.now += timeout
        if clock.now <= 0.5 + 1e-9:
            received[0] += 3

    took = recorder.drain(spin, lambda: received[0], lambda: alive, clock)
    assert received[0] == 30  # every message of the first 0.5 s taken
    assert took == pytest.approx(0.5 + quiet, abs=0.051)  # to the spin's 0.05 s


def test_the_recorder_stops_taking_after_drain_max_s():
    clock = FakeClock()

    def spin(timeout):  # a publisher that never stops
        clock.now += timeout

    count = iter(range(10**6))
    took = recorder.drain(spin, lambda: next(count), lambda: 1, clock)
    assert took == pytest.approx(recorder.DRAIN_MAX_S, abs=0.051)
