"""Support for the launch-free graph tests (test_nodes_graph.py, test_analyze.py): a
walking scenario, its parameter file, the node processes of one test, and a stand-in
controller node.

Scenario: the compass gait (config/compass_gait.yaml, rigid knees) on level ground,
started on its period-one passive gait of the -3 deg slope, driven by the library's UVG
law (``uvg_ros.control.uvg.UvgController``) for a* = -3 deg, so it walks on level ground
as it does passively on the slope (the fixed point is unstable, |eig| 4.3, but stays
within 1e-9 of the cycle for the few steps a test takes). The stand-in node is a
``ControllerNode`` around that controller, so the graph tests need no product
parameter file; the product ``uvg_controller`` node is exercised on a kneed design.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from rclpy.serialization import deserialize_message, serialize_message
from uvg_ros_msgs.msg import EffortCommand

from uvg_ros.control.uvg import UvgController, UvgLaw
from uvg_ros.model import params
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import MOTOR_NAMES
from uvg_ros.ros import rosenv, topics
from uvg_ros.ros.bag import BagReader
from uvg_ros.ros.node_params import UVG_CONTROLLER
from uvg_ros.ros.nodes import process
from uvg_ros.ros.nodes.controller_node import ControllerNode

REPO = Path(__file__).resolve().parents[1]
COMPASS = REPO / "config" / "compass_gait.yaml"
A_STAR_DEG = -3.0
#: Section state of the compass gait's passive fixed point on -3 deg (uvg_ros.gait,
#: residual 1.6e-13): [th1f, th1k, th2f, th2k, rates...], leg 1 in stance.
GAIT_Z = [0.2570354169014327, 0.0, -0.2570354169014339, 0.0,
          -1.2105718423984468, 0.0, -0.7124888247007342, 0.0]
PERIOD = 0.004
STEPS = 3
#: Bound on any one process or run, s.
BOUND = 60.0
#: biped_sim's standard views of the state, each recorded (wait_for_subscribers entries).
VIEWS = ["/joint_states=1", "/base_pose=1", "/base_twist=1"]


def as_received(msg, msg_type=None):
    """``msg`` as a subscriber gets it: a copy through its serialised bytes. A real
    publisher serialises at once, so the nodes reuse message objects after publishing
    them (biped_sim's ring of states); a stand-in publisher that kept the object itself
    would see every later change. ``msg`` may be the CDR bytes a node publishes
    (uvg_ros.ros.fixed_layout): then ``msg_type`` says what they hold."""
    if isinstance(msg, bytes):
        if msg_type is None:
            raise TypeError("as_received: CDR bytes need their msg_type")
        return deserialize_message(msg, msg_type)
    return deserialize_message(serialize_message(msg), type(msg))


def compass_scenario():
    """(model, q0, dq0, stance) of the compass-gait scenario."""
    model = BipedModel(params.load(COMPASS))
    q0, dq0 = model.state_from_reduced(np.array(GAIT_Z), 1)
    return model, q0, dq0, 1


def compass_uvg(model, period: float) -> UvgController:
    """The scenario's controller: UVG at a* = A_STAR_DEG, held for ``period`` s (the
    compass gait has no torso: it is its own passive reference)."""
    return UvgController(UvgLaw(model, math.radians(A_STAR_DEG)), period)


#: The recorder's default topics and /effort_command.
RECORDED_WITH_COMMANDS = [t.name for t in topics.ALL
                          if t.recorded or t is topics.EFFORT_COMMAND]


def write_params(path: Path, biped: Path, q0, dq0, stance, bag: Path, stand_in=True,
                 **sim) -> Path:
    """A parameter file of the scenario; ``stand_in``: with the section of the stand-in
    controller (for graphs started node by node; ``uvg-ros run`` knows no such node)."""
    data = {
        "/**": {"ros__parameters": {"biped_file": str(biped), "a_star_deg": A_STAR_DEG}},
        "biped_sim": {"ros__parameters": {
            "initial_q": [float(x) for x in q0], "initial_dq": [float(x) for x in dq0],
            "initial_stance": int(stance), "control_period": PERIOD, "steps": STEPS,
            "command_timeout": 5.0, "startup_timeout": 30.0, **sim}},
        # the commands too (not recorded by default), which these tests check
        "recorder": {"ros__parameters": {"bag_path": str(bag), "biped_file": str(biped),
                                         "topics": RECORDED_WITH_COMMANDS}},
        # biped_sim and the recorder hear the first command (the stand-in publishes no
        # diagnostics); a node that waits for neither would make that a race.
        StandInController.NAME: {"ros__parameters": {
            "wait_for_subscribers": ["/effort_command=2"]}},
    }
    if not stand_in:
        del data[StandInController.NAME]
    path.write_text(yaml.safe_dump(data))
    return path


def counters(status) -> dict:
    """The simulator's counts from a SimStatus, by short name."""
    return {"states": status.states_published, "resends": status.resends,
            "applied": status.commands_applied, "clamped": status.clamped_commands,
            "duplicates": status.duplicate_commands, "views": status.views_published,
            "batches": status.batches_published, "clocks": status.clocks_published,
            "foreign_rejected": status.foreign_rejected}


def recorded_states(bag: Path) -> list:
    """The states of a recording, in bag order: each BipedState of /biped_state_batch (and
    of /biped_state, where the recorder was asked for it too)."""
    out = []
    for m in BagReader(bag).messages(["/biped_state_batch", "/biped_state"]):
        out.extend(m.message.states if m.topic == "/biped_state_batch" else [m.message])
    return out


def check_recorded_counts(bag: Path, commands: bool | None = None, commands_lost: int = 0):
    """The bag holds every message the simulator's final /sim_status says it sent: each
    state once in /biped_state_batch (in order, seq without a gap, every batch of
    ``state_batch`` states but the last), each /biped_state (first sends and re-sends)
    where it was recorded too, standard view (/joint_states, /base_pose,
    /base_twist: one each per view), /clock message, applied torque and gait event (one per
    heelstrike, and the run's end unless interrupted). With ``commands`` (lockstep; None:
    when the bag has /effort_command, which the recorder records only when asked),
    every command the simulator saw too: applied, duplicate or rejected, all those not
    answering the final state (which the run ended before hearing); at most
    ``commands_lost`` of them missing (a controller killed mid-run). A recorder that
    drops a message fails here, on whichever topic it was. Returns (info, final)."""
    reader = BagReader(bag)
    final, states, answers, held, seqs, sizes = None, [], [], 0, [], []
    for m in reader.messages(["/sim_status", "/biped_state_batch", "/effort_command"]):
        stamp = (m.message.header.stamp.sec, m.message.header.stamp.nanosec)
        if m.topic == "/sim_status":
            final = m.message
        elif m.topic == "/biped_state_batch":
            sizes.append(len(m.message.states))
            assert m.message.states[0].seq == m.message.first_seq
            assert stamp == (m.message.states[-1].header.stamp.sec,
                             m.message.states[-1].header.stamp.nanosec)
            for state in m.message.states:
                states.append((state.header.stamp.sec, state.header.stamp.nanosec))
                seqs.append(state.seq)
                held += len(state.effort) > 0
        else:
            answers.append(stamp)
    info, c = reader.info, counters(final)
    assert not info.truncated, info.problem
    assert seqs == list(range(len(seqs))) and states == sorted(set(states))
    assert len(sizes) == c["batches"] and all(n == sizes[0] for n in sizes[:-1]), sizes
    assert sizes[-1] <= sizes[0]
    if "/biped_state" in info.counts:
        assert info.counts["/biped_state"] == c["states"] + c["resends"], c
    got = {t: info.counts.get(t, 0) for t in ("/joint_states", "/base_pose",
                                               "/base_twist", "/clock", "/gait_events")}
    assert len(states) == c["states"], (len(states), counters(final))
    assert got == {"/joint_states": c["views"],
                   "/base_pose": c["views"], "/base_twist": c["views"], "/clock": c["clocks"],
                   "/gait_events": final.steps_completed + (final.status != "interrupted")
                   }, (got, counters(final))
    # Every period held torques that the state ending it carries (the first has none).
    assert held == c["applied"], (held, counters(final))
    if commands is None:
        commands = "/effort_command" in info.counts
    if commands:
        seen = sum(1 for stamp in answers if stamp != states[-1])
        heard = c["applied"] + c["duplicates"] + final.rejected_commands
        assert heard - commands_lost <= seen <= heard, (seen, counters(final))
    return info, final


def held_torques(bag: Path) -> dict:
    """{stamp (ns) of a state: the torques (MOTOR_NAMES order) held from it on}, from the
    ``effort`` each recorded state carries for the period that led to it."""
    out = {}
    for msg in recorded_states(bag):
        if len(msg.effort):
            effort = dict(zip(msg.effort_name, msg.effort, strict=True))
            out[msg.effort_stamp.sec * 10**9 + msg.effort_stamp.nanosec] = [
                effort[n] for n in MOTOR_NAMES]
    return out


def check_views(model, bag: Path, views_period: float) -> int:
    """The standard views in the bag mirror the /biped_state of their stamp: on the
    compass gait (no torso) each motor joint of /joint_states is the coordinate of its
    name, its effort the torque held from the state before (zeros at the
    first), the hip is /base_pose's position and /base_twist's linear velocity, the
    frames are set; one view every ``views_period`` of sim time. Returns the views."""
    states = {}
    views: dict[str, list] = {"/joint_states": [], "/base_pose": [], "/base_twist": []}
    for msg in recorded_states(bag):
        states[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = msg
    for m in BagReader(bag).messages(list(views)):
        stamp = m.message.header.stamp.sec * 10**9 + m.message.header.stamp.nanosec
        views[m.topic].append((stamp, m.message))
    applied = held_torques(bag)
    order = sorted(states)
    held = {after: applied[before] for before, after in zip(order, order[1:], strict=False)
            if before in applied}
    held[order[0]] = [0.0] * 4
    assert model.n == 6 and list(states[order[0]].name)[2:] == list(MOTOR_NAMES)
    for stamp, js in views["/joint_states"]:
        q = dict(zip(states[stamp].name, states[stamp].position, strict=True))
        dq = dict(zip(states[stamp].name, states[stamp].velocity, strict=True))
        assert list(js.name) == list(MOTOR_NAMES) and js.header.frame_id == "hip"
        assert list(js.position) == [q[n] for n in MOTOR_NAMES]
        assert list(js.velocity) == [dq[n] for n in MOTOR_NAMES]
        assert list(js.effort) == held[stamp]
    for stamp, pose in views["/base_pose"]:
        s = states[stamp]
        assert pose.header.frame_id == "odom" and states[stamp].header.frame_id == "odom"
        p, o = pose.pose.position, pose.pose.orientation
        assert (p.x, p.y, p.z) == (s.position[0], 0.0, s.position[1])
        assert (o.x, o.y, o.z, o.w) == (0.0, 0.0, 0.0, 1.0)
    for stamp, twist in views["/base_twist"]:
        s, v = states[stamp], twist.twist.linear
        assert twist.header.frame_id == "hip"
        assert (v.x, v.y, v.z) == (s.velocity[0], 0.0, s.velocity[1])
    stamps = [[s for s, _ in views[t]] for t in views]
    assert stamps[0] == stamps[1] == stamps[2] and stamps[0][0] == order[0]
    gaps = np.diff(stamps[0]) * 1e-9
    assert len(gaps) and gaps.min() >= views_period - 1e-9
    assert gaps.max() < views_period + PERIOD + 1e-9  # the first state at or after each
    return len(stamps[0])


def check_markers(model, bag: Path, marker_period: float) -> int:
    """Each /biped_markers message draws the recorded state of its stamp: a line strip
    per part through ``stick_points`` of that state (x, 0, y), the ground 4 m long
    around the hip, one message every ``marker_period`` of sim time. Returns the count."""
    from uvg_ros.model.stick import stick_points

    states = {msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec: msg
              for msg in recorded_states(bag)}
    stamps = []
    for m in BagReader(bag).messages(["/biped_markers"]):
        *links, ground = m.message.markers
        stamp = ground.header.stamp.sec * 10**9 + ground.header.stamp.nanosec
        q = np.array(states[stamp].position)
        parts = stick_points(model, q)
        assert [(k.ns, k.id) for k in links] == [("biped", i) for i in range(len(parts))]
        for link, pts in zip(links, parts.values(), strict=True):
            assert link.header.stamp == ground.header.stamp
            got = [(p.x, p.y, p.z) for p in link.points]
            assert got == [(x, 0.0, y) for x, y in pts.tolist()]
        assert (ground.ns, [(p.x, p.z) for p in ground.points]) == \
            ("ground", [(q[0] - 2.0, 0.0), (q[0] + 2.0, 0.0)])
        stamps.append(stamp)
    gaps = np.diff(stamps) * 1e-9
    assert len(gaps) and gaps.min() >= marker_period - 1e-9
    assert gaps.max() < marker_period + PERIOD + 1e-9
    return len(stamps)


class Graph:
    """Node processes of one test, stopped (SIGINT, then SIGKILL) at the end."""

    def __init__(self, tmp: Path, domain: int):
        self.tmp, self.env = tmp, rosenv.ros_environment(domain_id=domain)
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str, argv: list[str], params: Path):
        log = open(self.tmp / f"{name}.log", "wb")  # noqa: SIM115
        self.procs[name] = subprocess.Popen(
            [sys.executable, *argv, "--ros-args", "--params-file", str(params)],
            env=self.env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        log.close()

    def node(self, name: str, params: Path):
        self.start(name, ["-m", f"uvg_ros.ros.nodes.{name}"], params)

    def log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text(errors="replace")

    def wait(self, name: str, timeout: float = BOUND) -> int:
        return self.procs[name].wait(timeout)

    def wait_for_log(self, name: str, text: str, timeout: float = BOUND):
        end = time.monotonic() + timeout
        while text not in self.log(name):
            assert time.monotonic() < end, f"{name} never logged {text!r}:\n{self.log(name)}"
            assert self.procs[name].poll() is None, f"{name} died:\n{self.log(name)}"
            time.sleep(0.05)

    def stop(self, name: str) -> int:
        proc = self.procs[name]
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        return proc.returncode

    def close(self):
        for name in list(self.procs):
            self.stop(name)


class StandInController(ControllerNode):
    """The scenario's UVG as a node, without parameters or diagnostics.

    With UVG_TEST_BAD_COMMANDS=1 in the environment it first sends, for every state,
    a command with the wrong names, one with a NaN and one with three efforts for four
    names, and scales the good one by 100 (beyond any sensible torque limit): the
    simulator's rejections and limits at work."""

    NAME, LABEL = "test_controller", "test_uvg"
    PARAMS = tuple(p for p in UVG_CONTROLLER if p.name == "wait_for_subscribers")
    bad = os.environ.get("UVG_TEST_BAD_COMMANDS") == "1"

    def build(self, values):
        model = compass_scenario()[0]
        return model, compass_uvg(model, 0.0)

    def reply(self, stamp, tau):
        if self.bad:
            for names, efforts in ((["a", "b", "c", "d"], [0.0] * 4),
                                   (list(MOTOR_NAMES), [math.nan] * 4),
                                   (list(MOTOR_NAMES), [0.0] * 3)):
                wrong = EffortCommand(name=names, effort=efforts, controller="bad")
                wrong.header.stamp.sec, wrong.header.stamp.nanosec = stamp
                self.pub_command.publish(wrong)
            tau = 100.0 * tau
        super().reply(stamp, tau)


def controller_main(args=None) -> int:
    return process.run(StandInController, StandInController.NAME, args)


if __name__ == "__main__":
    sys.exit(controller_main())
