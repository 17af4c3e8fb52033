"""Launch-free integration tests of the ROS 2 graph: real node processes over Fast DDS
(and, first, the controller nodes' base class in this process).

Each test gets its own ROS_DOMAIN_ID (``domain_id`` fixture) with localhost discovery,
starts the nodes as subprocesses (``python -m uvg_ros.ros.nodes.<node>`` or
``uvg-ros run``) and bounds every wait.

Equality with the library: a lockstep run makes the same calls as
``uvg_ros.sim.session.reference_run`` in one process (state -> torques -> advance one
control period) with the same float64 numbers carried through CDR, so step count,
speed and the monitor's COT must agree to rounding (1e-12 relative). Against
``Simulator.run`` + ``cot.trajectory_cot`` (the batch library path) the trajectory is the
same, so steps and speed agree to rounding too, but the COT integral is sampled
differently around each heelstrike (the batch recorder adds samples at the impact, the
stream samples only control instants): that is at most one control period of motor
power per step, i.e. a relative difference below period / step period (0.004 / 0.58 s
= 0.7 %); the test allows 1 %.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import rclpy
import yaml
from graph_support import (
    A_STAR_DEG,
    BOUND,
    COMPASS,
    PERIOD,
    STEPS,
    VIEWS,
    Graph,
    as_received,
    check_markers,
    check_recorded_counts,
    check_views,
    compass_scenario,
    compass_uvg,
    counters,
    held_torques,
    recorded_states,
    write_params,
)
from uvg_ros_msgs.msg import BipedState, EffortCommand

from uvg_ros.model.names import MOTOR_NAMES, coordinate_names
from uvg_ros.ros import rosenv
from uvg_ros.ros.bag import BagReader
from uvg_ros.ros.nodes.controller_node import ControllerNode

REPO = Path(__file__).resolve().parents[1]
KNEED = REPO / "test" / "data" / "kneed_test.yaml"
WAIT = ["/biped_state=1", "/biped_state_batch=2", *VIEWS, "/gait_events=2", "/sim_status=1",
        "/clock=1", "/biped_markers=1"]


@pytest.fixture
def graph(tmp_path, domain_id):
    g = Graph(tmp_path, domain_id)
    yield g
    g.close()


def read_bag(path: Path) -> dict:
    reader = BagReader(path)
    out = {"events": [], "reports": [], "status": [], "states": 0}
    for m in reader.messages():
        if m.topic == "/gait_events":
            out["events"].append(m.message)
        elif m.topic == "/cot_report":
            out["reports"].append(m.message)
        elif m.topic == "/sim_status":
            out["status"].append(m.message)
    out["info"] = reader.info
    return out


def eq25_from_bag(model, bag: Path, hip_x0: float) -> tuple[float, float]:
    """Eq. 25 COT of a recorded run, from the bag alone and written out here: the
    trapezoid over the control instants of sum_i |tau_i omega_i| (and, to show the
    difference matters, of sum_i tau_i omega_i), over M g times the hip's advance to the
    last heelstrike. The compass gait has no torso: each motor turns its own joint
    coordinate, so omega_i is that joint's velocity, read by name."""
    states, strikes = {}, []
    torques = {stamp: np.array(tau) for stamp, tau in held_torques(bag).items()}  # ns keys
    for msg in recorded_states(bag):
        velocity = dict(zip(msg.name, msg.velocity, strict=True))
        states[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = np.array(
            [velocity[n] for n in MOTOR_NAMES])
    for m in BagReader(bag).messages(["/gait_events"]):
        if m.message.event == "heelstrike":
            strikes.append(m.message.hip_x)
    stamps = sorted(torques)
    power = np.array([torques[s] * states[s] for s in stamps])
    t = np.array(stamps) * 1e-9
    weight = model.params.total_mass * model.params.gravity * (strikes[-1] - hip_x0)
    return (float(np.trapezoid(np.abs(power).sum(axis=1), t)) / weight,
            float(np.trapezoid(power.sum(axis=1), t)) / weight)


# --------------------------------------------------------------------------- tests


@dataclass
class _Ramp:
    """A library controller: torques [t, 0, 0, 0], non-finite from t = 3 s on;
    ``asked`` lists the times of the states it was asked about."""

    period: float = 0.0
    asked: list = field(default_factory=list)

    def torques(self, state):
        self.asked.append(state.t)
        return np.array([state.t if state.t < 3.0 else math.nan, 0.0, 0.0, 0.0])


class _RampNode(ControllerNode):
    NAME, LABEL = "test_ramp", "ramp"

    def build(self, values):
        return compass_scenario()[0], _Ramp()

    def diagnostics(self, error, solve_time):
        return {"solve_time": solve_time, "success": error is None,
                "solver_status": "ok" if error is None else str(error)}


def biped_state(model, sec: int, names=None) -> BipedState:
    names = list(coordinate_names(model.n)) if names is None else names
    msg = BipedState(name=names, position=[0.1] * len(names), velocity=[0.0] * len(names),
                     stance_leg=1)
    msg.header.stamp.sec = sec
    return msg


def test_a_controller_node_echoes_stamps_answers_resends_and_counts_failures(domain_id):
    """ControllerNode in this process, its publishers replaced by lists."""
    rclpy.init(domain_id=domain_id)
    try:
        node = _RampNode()
        sent, diags = [], []
        node.pub_command = SimpleNamespace(
            publish=lambda m: sent.append(as_received(m, EffortCommand)))
        node.pub_diag = SimpleNamespace(publish=lambda m: diags.append(as_received(m)))
        node.diagnostics_every = 2
        model = node.model
        node.on_state(biped_state(model, 1))
        node.on_state(biped_state(model, 1))  # re-sent: the same answer, no new call
        node.on_state(biped_state(model, 2))
        node.on_state(biped_state(model, 4, ["hip_x"]))  # names missing
        node.on_state(biped_state(model, 3))  # non-finite torques
        assert [(m.header.stamp.sec, m.state_seq, m.effort[0]) for m in sent] == [
            (1, 0, 1.0), (1, 0, 1.0), (2, 1, 2.0)]
        assert sent[0] == sent[1] and node.controller.asked == [1.0, 2.0, 3.0]
        assert all(list(m.name) == list(MOTOR_NAMES) and m.controller == "ramp" for m in sent)
        assert (node.answered, node.failures) == (2, 2)
        # Four updates (two answered, two refused), every second one published.
        assert [(d.update_count, d.success) for d in diags] == [(2, True), (4, False)]
        assert "returned" in diags[1].solver_status
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_lockstep_run_equals_library_and_bag_reads_back(graph, tmp_path):
    model, q0, dq0, stance = compass_scenario()
    bag = tmp_path / "run.mcap"
    params = write_params(tmp_path / "run.yaml", COMPASS, q0, dq0, stance, bag,
                          wait_for_subscribers=WAIT)
    graph.node("recorder", params)
    graph.node("cot_monitor", params)
    graph.start("controller", [str(REPO / "test" / "graph_support.py")], params)
    graph.node("biped_sim", params)
    assert graph.wait("biped_sim") == 0, graph.log("biped_sim")
    for name in ("controller", "cot_monitor", "recorder"):
        assert graph.stop(name) == 0, graph.log(name)

    # The library, the same scenario in one process.
    from uvg_ros.metrics.cot import trajectory_cot
    from uvg_ros.metrics.cot_stream import CotStream
    from uvg_ros.sim.session import SimSession, reference_run
    from uvg_ros.sim.simulator import Simulator

    law = compass_uvg(model, PERIOD)
    stream = CotStream(model)
    ref = reference_run(SimSession(model, 0.0, PERIOD, q0, dq0, stance, steps=STEPS), law,
                        stream)
    batch = Simulator(model, 0.0, law).run(q0, dq0, stance, STEPS)

    got = read_bag(bag)
    strikes = [e for e in got["events"] if e.event == "heelstrike"]
    final = got["status"][-1]
    assert final.status == "done" and final.steps_completed == STEPS == ref.steps
    assert [e.event for e in got["events"]] == ["heelstrike"] * STEPS + ["done"]
    assert len(batch.steps) == STEPS and batch.failure is None
    speed = (strikes[-1].hip_x - q0[0]) / sum(e.step_period for e in strikes)
    assert speed == pytest.approx(ref.speed, rel=1e-12)
    batch_speed = (batch.steps[-1].hip_x - q0[0]) / sum(s.step_period for s in batch.steps)
    assert speed == pytest.approx(batch_speed, rel=1e-12)
    monitor = got["reports"][-1]
    assert [r.step_index for r in got["reports"]] == list(range(STEPS))
    assert monitor.cumulative_cot == pytest.approx(stream.cumulative_cot, rel=1e-12)
    assert monitor.cumulative_cot == pytest.approx(trajectory_cot(model, batch)["cot"],
                                                   rel=0.01)
    # UVG at a* replicates the slope: COT near sin|a*| (paper §IV.B), within 5 %.
    assert monitor.cumulative_cot == pytest.approx(math.sin(math.radians(3.0)), rel=0.05)
    # Eq. 25 written out on the recorded messages, without the library's COT code.
    absolute, net = eq25_from_bag(model, bag, q0[0])
    assert monitor.cumulative_cot == pytest.approx(absolute, rel=1e-12)  # summation order
    assert abs(net - absolute) > 0.01 * absolute  # the motors brake too: |P| is not P

    # Message counts: what the simulator says it sent (and heard) is what the bag holds.
    info, _ = check_recorded_counts(bag, commands=True)
    assert info.counts["/cot_report"] == STEPS
    # The standard views (/joint_states, /base_pose, /base_twist) mirror the states.
    assert check_views(model, bag, 0.02) == info.counts["/joint_states"] > 10
    # The stick figure of /biped_markers draws the recorded state of its stamp.
    assert check_markers(model, bag, 0.04) == info.counts["/biped_markers"] > 5
    meta = info.channels["/biped_state_batch"][1]
    assert meta["topic_type_hash"].startswith("RIHS01_")
    assert "reliability: reliable" in meta["offered_qos_profiles"]

    # Other readers: mcap + mcap_ros2, and rosbags, decode every message.
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    with open(bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        decoded = sum(1 for _ in reader.iter_decoded_messages())
    with AnyReader([bag]) as ar:
        assert sum(1 for conn, _, raw in ar.messages()
                   if ar.deserialize(raw, conn.msgtype) is not None) == decoded
    assert decoded == sum(info.counts.values())

    # The offline analysis recomputes the monitor's figures from the bag alone.
    from uvg_ros.ros.analyze import analyze

    result = analyze(bag)
    assert result["steps"] == STEPS and result["monitor_max_abs_diff"] == 0.0
    assert result["cot"] == monitor.cumulative_cot
    assert result["speed_mps"] == pytest.approx(speed, rel=1e-12)


def test_killing_the_controller_ends_the_run_with_controller_timeout(graph, tmp_path):
    model, q0, dq0, stance = compass_scenario()
    bag = tmp_path / "kill.mcap"
    params = write_params(tmp_path / "kill.yaml", COMPASS, q0, dq0, stance, bag, steps=0,
                          control_period=0.002, command_timeout=1.0,
                          wait_for_subscribers=["/biped_state=1", "/biped_state_batch=1",
                                                *VIEWS, "/sim_status=1"])
    graph.node("recorder", params)
    graph.start("controller", [str(REPO / "test" / "graph_support.py")], params)
    graph.node("biped_sim", params)
    graph.wait_for_log("biped_sim", "starting the run")
    # Killed while the compass walks: 0.5 s of the lockstep loop can be ~6 s of walking,
    # and the stand-in's gait falls by then (status 'fall').
    time.sleep(0.1)
    graph.procs["controller"].kill()
    killed = time.monotonic()
    assert graph.wait("biped_sim", timeout=15.0) == 2, graph.log("biped_sim")
    took = time.monotonic() - killed
    assert took < 1.0 + 5.0, f"the simulator needed {took:.1f} s to notice"
    assert graph.stop("recorder") == 0
    got = read_bag(bag)
    assert got["status"][-1].status == "controller_timeout"
    # The commands: a publisher killed by SIGKILL can die inside a publish, after its
    # sample reached the simulator's reader and before the recorder's (one such command
    # has been lost), and what it had sent and the recorder had not yet taken has no
    # writer left to repair it. So the bag holds the commands the simulator heard but
    # for at most those of the controller's last 0.1 s (50 at this 500 Hz).
    check_recorded_counts(bag, commands=True, commands_lost=50)
    assert got["events"][-1].event == "timeout"
    assert "controller_timeout" in graph.log("biped_sim")


def test_bad_commands_are_rejected_and_big_ones_clamped(graph, tmp_path):
    model, q0, dq0, stance = compass_scenario()
    bag = tmp_path / "bad.mcap"
    params = write_params(tmp_path / "bad.yaml", COMPASS, q0, dq0, stance, bag, steps=0,
                          max_time=0.1, torque_limits=[0.5, 0.5, 0.5, 0.5],
                          wait_for_subscribers=["/biped_state=1", "/biped_state_batch=1",
                                                *VIEWS, "/sim_status=1"])
    graph.env["UVG_TEST_BAD_COMMANDS"] = "1"
    graph.node("recorder", params)
    graph.start("controller", [str(REPO / "test" / "graph_support.py")], params)
    graph.node("biped_sim", params)
    assert graph.wait("biped_sim") == 0, graph.log("biped_sim")
    assert graph.stop("recorder") == 0
    applied = list(held_torques(bag).values())
    final = read_bag(bag)["status"][-1]
    c = counters(final)
    assert final.status == "done" and c["applied"] == len(applied) == 25
    assert final.rejected_commands == 3 * c["applied"]
    assert c["clamped"] == c["applied"]
    assert max(abs(x) for effort in applied for x in effort) == 0.5
    assert "rejected effort command" in graph.log("biped_sim")
    check_recorded_counts(bag, commands=True)


def test_realtime_mode_paces_the_run_by_the_wall_clock(graph, tmp_path):
    model, q0, dq0, stance = compass_scenario()
    bag = tmp_path / "rt.mcap"
    params = write_params(tmp_path / "rt.yaml", COMPASS, q0, dq0, stance, bag, steps=1,
                          mode="realtime", wait_for_subscribers=[
                              "/biped_state=1", "/biped_state_batch=1", *VIEWS,
                              "/sim_status=1"])
    graph.node("recorder", params)
    graph.start("controller", [str(REPO / "test" / "graph_support.py")], params)
    graph.node("biped_sim", params)
    graph.wait_for_log("biped_sim", "starting the run")
    started = time.monotonic()
    assert graph.wait("biped_sim") == 0, graph.log("biped_sim")
    wall = time.monotonic() - started
    assert graph.stop("controller") == 0 and graph.stop("recorder") == 0
    reader = BagReader(bag)
    answers = {}
    for m in reader.messages(["/effort_command"]):
        stamp = m.message.header.stamp.sec * 10**9 + m.message.header.stamp.nanosec
        answers[stamp] = list(m.message.effort)
    applied = list(held_torques(bag).items())
    final = read_bag(bag)["status"][-1]
    c = counters(final)
    # On this loaded machine nearly every tick holds a command several periods old (356
    # of 357 seen at load 9.5); the unstable gait (|eig| 4.3 per step) once fell in its
    # second step from that, but its first step ended in the heelstrike in every run.
    assert (final.status, final.steps_completed) == ("done", 1)
    # Every tick holds one command for one period, the last one until the heelstrike
    # that ends the run: the simulated time is the ticks'.
    assert c["applied"] == len(applied) and c["clamped"] == 0
    assert (len(applied) - 1) * PERIOD < final.sim_time <= len(applied) * PERIOD
    # A missed deadline is a tick that held something else than the controller's answer
    # to the state it stepped from (an older answer, or the last torques again).
    missed = sum(1 for stamp, effort in applied if answers.get(stamp) != effort)
    assert final.missed_deadlines == missed
    # Paced by the wall clock: the simulated time did not run ahead of it.
    assert final.sim_time <= wall
    # Realtime overwrites a pending command with a newer one uncounted: states only.
    check_recorded_counts(bag, commands=False)


def run_cli(args, env, timeout=BOUND, **kw):
    return subprocess.run([sys.executable, "-m", "uvg_ros.cli", *args], env=env,
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL, **kw)


def kneed_state():
    from uvg_ros.model import params
    from uvg_ros.model.equations import BipedModel

    model = BipedModel(params.load(KNEED))
    z = np.array([0.2, 0.0, -0.2, 0.0, -0.3, -1.0, 0.0, -0.5, 0.0, 0.0])
    q0, dq0 = model.state_from_reduced(z, 1)
    return model, q0, dq0


def test_uvg_run_with_the_product_controller_equals_library(tmp_path, domain_id):
    """uvg-ros run, UVG node, a kneed design with torso that buckles in its first step:
    the graph reports the library's failure at the library's time."""
    model, q0, dq0 = kneed_state()
    bag = tmp_path / "kneed.mcap"
    params = write_params(tmp_path / "kneed.yaml", KNEED, q0, dq0, 1, bag,
                          stand_in=False)
    env = rosenv.ros_environment(domain_id=domain_id)
    done = run_cli(["run", "--params", str(params), "--json"], env)
    assert done.returncode == 1, done.stderr
    summary = json.loads(done.stdout)

    from uvg_ros.control.uvg import UvgController, UvgLaw
    from uvg_ros.gait.passive import passive_model
    from uvg_ros.sim.session import SimSession, reference_run

    session = SimSession(model, 0.0, PERIOD, q0, dq0, 1, steps=STEPS)
    ref = reference_run(session, UvgController(UvgLaw(passive_model(model.params),
                                                      math.radians(A_STAR_DEG)), PERIOD))
    assert summary["status"] == ref.status == "knee_buckle"
    assert summary["sim_time_s"] == pytest.approx(session.sim.failure.time, abs=1e-12)
    assert summary["bag"] == str(bag) and summary["joint_states_lost"] == 0
    assert summary["exit_codes"]["uvg_controller"] == 0
    got = read_bag(bag)
    assert got["events"][-1].event == "knee_buckle"
    check_recorded_counts(bag, commands=True)


def test_sigint_to_uvg_ros_run_leaves_a_readable_bag(tmp_path, domain_id):
    _, q0, dq0 = kneed_state()
    bag = tmp_path / "interrupted.mcap"
    # 1e-4 s periods: the 0.24 s to the knee buckle take a few seconds of round trips.
    params = write_params(tmp_path / "int.yaml", KNEED, q0, dq0, 1, bag, stand_in=False,
                          control_period=0.0001)
    env = rosenv.ros_environment(domain_id=domain_id)
    proc = subprocess.Popen([sys.executable, "-m", "uvg_ros.cli", "run", "--params",
                             str(params), "--json"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    sim_log = bag.with_suffix(".logs") / "biped_sim.log"
    end = time.monotonic() + BOUND
    while not (sim_log.is_file() and "starting the run" in sim_log.read_text()):
        assert time.monotonic() < end and proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=BOUND)
    assert proc.returncode == 130, err
    summary = json.loads(out)
    assert summary["status"] == "interrupted" and summary["problems"] == []
    # Stopped mid-run, the bag still holds every message the simulator says it sent.
    _, final = check_recorded_counts(bag, commands=True)
    assert final.status == "interrupted" and counters(final)["states"] > 0
    assert summary["joint_states_lost"] == 0


# --------------------------------------------------------------------------- bad input


def bad_file(tmp_path: Path, name: str, **sections) -> Path:
    base = {"/**": {"ros__parameters": {"biped_file": str(KNEED)}},
            "biped_sim": {"ros__parameters": {}}}
    for section, values in sections.items():
        key = "/**" if section == "all" else section
        base.setdefault(key, {"ros__parameters": {}})["ros__parameters"].update(values)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(base))
    return path


def one_line_error(proc) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr, proc.stderr
    assert len(lines) == 1, proc.stderr
    return lines[0]


@pytest.mark.parametrize("case, sections, words", [
    ("wrong type", {"biped_sim": {"control_period": 1}}, ["control_period", "double"]),
    ("out of range", {"biped_sim": {"control_period": 5.0}}, ["control_period", "[0.0001"]),
    ("unknown controller", {"all": {"controller": "pid"}}, ["controller", "'pid'"]),
    ("unknown key", {"biped_sim": {"control_perod": 0.001}}, ["control_perod"]),
    ("bad choice", {"biped_sim": {"mode": "fast"}}, ["mode", "lockstep"]),
    ("missing biped file", {"all": {"biped_file": "/no/such/biped.yaml"}}, ["biped_file"]),
])
def test_bad_parameter_files_fail_with_one_line(tmp_path, case, sections, words):
    path = bad_file(tmp_path, "bad.yaml", **sections)
    line = one_line_error(run_cli(["run", "--params", str(path)], rosenv.ros_environment()))
    for word in words:
        assert word in line, line


def test_missing_parameter_file_fails_with_one_line(tmp_path):
    line = one_line_error(run_cli(["run", "--params", str(tmp_path / "nope.yaml")],
                                  rosenv.ros_environment()))
    assert "nope.yaml" in line and "no such" in line


@pytest.mark.parametrize("sections, words", [
    ({"biped_sim": {"control_period": 1}}, ["biped_sim", "control_period", "double"]),
    ({"biped_sim": {"steps": -3}}, ["biped_sim", "steps", "[0"]),
    ({"biped_sim": {"torque_limits": [1.0, 2.0]}}, ["torque_limits", "4 entries"]),
])
def test_a_node_rejects_a_bad_parameter_with_one_line(tmp_path, domain_id, sections, words):
    path = bad_file(tmp_path, "node.yaml", **sections)
    proc = subprocess.run([sys.executable, "-m", "uvg_ros.ros.nodes.biped_sim", "--ros-args",
                           "--params-file", str(path)],
                          env=rosenv.ros_environment(domain_id=domain_id), capture_output=True,
                          text=True, timeout=BOUND, stdin=subprocess.DEVNULL)
    line = one_line_error(proc)
    assert proc.returncode == 1
    for word in words:
        assert word in line, line


def test_a_node_rejects_a_missing_parameter_file(tmp_path, domain_id):
    proc = subprocess.run([sys.executable, "-m", "uvg_ros.ros.nodes.cot_monitor", "--ros-args",
                           "--params-file", str(tmp_path / "gone.yaml")],
                          env=rosenv.ros_environment(domain_id=domain_id), capture_output=True,
                          text=True, timeout=BOUND, stdin=subprocess.DEVNULL)
    assert "gone.yaml" in one_line_error(proc)

