"""NMPC (paper §III.B, eq. 24) tracking the committed TOPT trajectory at 0.3 m/s.

The library simulator is the "perfect model": the NMPC predicts with the same rhs the
simulator integrates. What remains between them is the reference itself (trapezoidal
collocation holds the dynamics at the nodes only, 12 ms apart; its torques are linear
between nodes while the NMPC holds each for Ts = 25 ms) and the stiff kneecap near the
knee bounds, so the reference is reproduced closely but not exactly: over one step the
angles stay within 0.5 deg (observed 0.23) and the heelstrike within 2 ms of T.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import design_support
import numpy as np
import pytest
import yaml
from design_support import DESIGN, REPO, TRAJECTORY
from run_support import run_stack

from uvg_ros.control import nmpc
from uvg_ros.control.sqp import GaussNewtonSqp
from uvg_ros.errors import UvgError
from uvg_ros.gait.nmpc_walk import TrackingErrors, tracking_errors, walk_nmpc
from uvg_ros.io.jsonsafe import plain
from uvg_ros.model import relabel
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import ModelMismatch
from uvg_ros.optim.verify import initial_full_state
from uvg_ros.ros import node_params, rosenv
from uvg_ros.ros.bag import BagReader
from uvg_ros.sim.controller import Controller, State
from uvg_ros.sim.simulator import Simulator

design, model, reference = (design_support.design, design_support.model,
                            design_support.reference)


@pytest.fixture(scope="module")
def problem(model):
    return nmpc.NmpcProblem(model, nmpc.NmpcSettings())


def test_perfect_model_reproduces_the_reference_over_a_step(model, reference, problem):
    ctrl = nmpc.NmpcController(model, reference, problem=problem)
    assert isinstance(ctrl, Controller)
    q0, dq0, stance = initial_full_state(model, reference)
    traj = Simulator(model, 0.0, ctrl).run(q0, dq0, stance, steps=1)
    assert traj.status == "ok" and len(traj.steps) == 1
    assert traj.steps[0].step_period == pytest.approx(reference.period, abs=2e-3)
    errors = tracking_errors(model, reference, traj)
    assert errors.per_step_max_angle_error_deg[0] < 0.5
    assert ctrl.fallbacks == 0 and ctrl.updates >= reference.period / ctrl.settings.sample_time
    # the torques stay near the feedforward: the reference is nearly consistent
    assert np.max(np.abs(traj.tau)) < 1.5 * np.max(np.abs(reference.u))


def test_the_economic_residuals_add_up_to_the_smoothed_absolute_motor_work(model,
                                                                          problem):
    """The economic variant's extra residuals, squared and summed, are w_e times the
    trapezoid over each stage of eq. 25's absolute power sqrt(P^2 + delta^2) (P = u *
    omega, omega the motor's joint rate as metrics.cot multiplies it), on the states the
    prediction itself reports; the tracking residuals before them are unchanged."""
    w, delta = 2.0, 0.05
    settings = nmpc.NmpcSettings(economic_weight=w, economic_smoothing=delta)
    economic = nmpc.NmpcProblem(model, settings)
    p, m, nx = settings.horizon, settings.control_horizon, economic.nx
    rng = np.random.default_rng(3)
    z = np.array([0.09, 0.0, -0.19, 0.0, -1.42, -0.9, 0.0, -1.1, 2.0, 0.05])
    U = rng.uniform(-1.5, 1.5, 4 * m)
    args = (np.tile(z, p), np.zeros(4 * p), np.ones(nx * p), np.ones(4 * p))
    r0, _ = problem.merit(z, U, *args)
    r, g = economic.merit(z, U, *args)
    r0, r, g = (np.asarray(a).ravel() for a in (r0, r, g))
    assert len(r) == len(r0) + 8 * p
    assert r[:len(r0)] == pytest.approx(r0, rel=1e-12)
    states = [z] + list(g[3 * p:3 * p + p * nx].reshape(p, nx))
    omega = [model.actuation[2:].T @ x[model.n_angles:] for x in states]
    work = 0.0
    for i in range(p):
        u = U[4 * min(i, m - 1):4 * min(i, m - 1) + 4]
        ends = [np.sqrt((u * omega[k]) ** 2 + delta ** 2) for k in (i, i + 1)]
        work += settings.sample_time * float(np.sum(ends[0] + ends[1])) / 2
    assert float(np.sum(r[len(r0):] ** 2)) == pytest.approx(w * work, rel=1e-9)


@pytest.mark.parametrize("target, lo, expected", [
    ((2.0, -3.0), -np.inf, (1.0, -1.0)),   # the box binds, the soft bound is off
    ((0.0, 0.0), 0.5, (0.5, 0.0)),         # the soft bound g = x0 >= 0.5 binds
])
def test_sqp_solves_a_bounded_least_squares_problem(target, lo, expected):
    """min |x - target|^2 + rho max(0, lo - x0), |x| <= 1: r is linear, so one
    Gauss-Newton step lands on the solution. rho = 10 exceeds the cost's slope at the
    bound (2 * 0.5), so the L1 penalty is exact."""
    c = np.asarray(target)

    def linearise(x):
        return x - c, np.eye(2), x[:1], np.eye(2)[:1]

    def evaluate(x):
        return x - c, x[:1]

    out = GaussNewtonSqp(2, 1).solve(np.zeros(2), linearise, evaluate, -np.ones(2),
                                     np.ones(2), [lo], 10.0, 10, 1e-9)
    assert out.status == "converged" and not out.failed
    # DAQP solves the QP to machine precision; 1e-9 leaves room for its tolerances
    assert np.allclose(out.x, expected, atol=1e-9)


def test_reference_re_indexed_at_heelstrike_with_legs_relabelled(model, reference, problem):
    """A state with leg 2 in stance is the mirror (W) of one with leg 1: the NMPC must
    answer with the mirrored torques, and its step clock restarts at the heelstrike."""
    z = reference.z[:, 4]
    q1, dq1 = model.state_from_reduced(z, 1)
    q2, dq2 = model.state_from_reduced(relabel.minimal(model.n_angles) @ z, 2)
    t_step = reference.t[4]
    a = nmpc.NmpcController(model, reference, problem=problem)
    a.update(State(0.0, q1, dq1, 1))          # a step on leg 1 starts at t = 0
    tau1 = a.update(State(t_step, q1, dq1, 1)).tau
    b = nmpc.NmpcController(model, reference, problem=problem)
    b.update(State(0.0, *model.state_from_reduced(reference.z[:, 0], 1), 1))
    b.update(State(10.0, q2, dq2, 2))         # heelstrike onto leg 2 at t = 10 s
    tau2 = b.update(State(10.0 + t_step, q2, dq2, 2)).tau
    # equal up to the SQP's stopping tolerance (the step clocks differ by rounding)
    tol = nmpc.NmpcSettings().step_tolerance
    assert np.allclose(tau2, relabel.motors(tau1), rtol=0, atol=tol)
    assert np.all(np.isfinite(tau1))


def test_torques_are_held_between_samples(model, reference, problem):
    ctrl = nmpc.NmpcController(model, reference, problem=problem)
    q, dq = model.state_from_reduced(reference.z[:, 0], 1)
    ts = ctrl.settings.sample_time
    first = ctrl.update(State(0.0, q, dq, 1))
    held = ctrl.update(State(0.8 * ts, q, dq, 1))
    again = ctrl.update(State(ts, q, dq, 1))
    assert first.solved and not held.solved and again.solved
    assert np.array_equal(held.tau, first.tau) and ctrl.updates == 2


class _BrokenProblem:
    """Stands in for NmpcProblem: its predictions are NaN (a failed solve)."""

    def __init__(self, real):
        self.p, self.m, self.nx, self.nu = real.p, real.m, real.nx, real.nu
        self.ng, self.n_soft = real.ng, real.n_soft

    def eval(self, *args):
        n = self.nx * self.p + 4 * self.p
        return (np.full(n, np.nan), np.full((n, self.nu), np.nan), np.full(self.ng, np.nan),
                np.full((self.ng, self.nu), np.nan))

    def merit(self, *args):
        return np.full(self.nx * self.p + 4 * self.p, np.nan), np.full(self.ng, np.nan)


def test_failed_solve_falls_back_to_the_feedforward_and_is_counted(model, reference, problem):
    ctrl = nmpc.NmpcController(model, reference, problem=_BrokenProblem(problem))
    q, dq = model.state_from_reduced(reference.z[:, 0], 1)
    ctrl.update(State(0.0, q, dq, 1))  # the step (and its clock) starts here
    q, dq = model.state_from_reduced(reference.z[:, 6], 1)
    out = ctrl.update(State(reference.t[6], q, dq, 1))
    assert out.fallback and out.status.startswith("fallback")
    assert np.all(np.isfinite(out.tau))
    assert np.allclose(out.tau, reference.interp(reference.t[6])[1])
    assert ctrl.fallbacks == 2 and ctrl.summary()["fallbacks"] == 2


def test_non_finite_state_raises_instead_of_returning_nan(model, reference, problem):
    ctrl = nmpc.NmpcController(model, reference, problem=problem)
    q, dq = model.state_from_reduced(reference.z[:, 0], 1)
    q[3] = np.nan
    with pytest.raises(UvgError, match="non-finite"):
        ctrl.update(State(0.0, q, dq, 1))


def test_reference_for_other_model_parameters_is_refused(design, reference):
    other = BipedModel(dataclasses.replace(
        design, torso=dataclasses.replace(design.torso, mass=21.0)))
    with pytest.raises(ModelMismatch, match="torso.mass"):
        nmpc.NmpcController(other, reference)


@pytest.mark.parametrize("change, words", [
    ({"control_horizon": 5}, "control_horizon"),   # above the horizon p = 4
    ({"q_stage": (1.0, 1.0)}, "q_stage"),
    ({"phase": "space"}, "phase"),
    ({"r": -1.0}, ">= 0"),
])
def test_bad_settings_are_refused(change, words):
    with pytest.raises(UvgError, match=words):
        dataclasses.replace(nmpc.NmpcSettings(), **change).check()


def test_node_parameter_defaults_equal_the_library_settings():
    table = {p.name: p.default for p in node_params.NMPC_CONTROLLER}
    defaults = nmpc.NmpcSettings()
    for field in dataclasses.fields(defaults):
        if field.name in table:
            value = getattr(defaults, field.name)
            expected = list(value) if isinstance(value, tuple) else value
            assert table[field.name] == expected, field.name
    assert set(table) - {f.name for f in dataclasses.fields(defaults)} == {
        "biped_file", "trajectory_file", "diagnostics_every", "wait_for_subscribers",
        "executor", "realtime_priority", "sched_slice_us"}


def test_nmpc_run_file_starts_on_the_trajectory(model, reference):
    run = yaml.safe_load((REPO / "config" / "nmpc.yaml").read_text())
    sim = run["biped_sim"]["ros__parameters"]
    q0, dq0, stance = initial_full_state(model, reference)
    assert np.allclose(sim["initial_q"], q0, atol=1e-15)
    assert np.allclose(sim["initial_dq"], dq0, atol=1e-15)
    assert sim["initial_stance"] == stance
    section = run["nmpc_controller"]["ros__parameters"]
    settings = nmpc.settings_from(section)
    assert settings == nmpc.NmpcSettings()  # the file documents the defaults


def _walk_cli(steps):
    cmd = [sys.executable, "-m", "uvg_ros.cli", "walk", "--params", str(DESIGN),
           "--controller", "nmpc", "--trajectory", str(TRAJECTORY), "--steps", str(steps),
           "--json"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600,
                          stdin=subprocess.DEVNULL)


def _same_figures(got, expected, where="report"):
    """``got`` (parsed JSON) equals ``expected`` (plain data): strings, counters and
    structure exactly, floats to rel 1e-9 (the same computation in another process;
    room for rounding only). Wall-clock solve times are not figures of the walk."""
    if isinstance(expected, dict):
        expected = {k: v for k, v in expected.items() if not k.startswith("solve_time")}
        got = {k: v for k, v in got.items() if not k.startswith("solve_time")}
        assert sorted(got) == sorted(expected), where
        for key in expected:
            _same_figures(got[key], expected[key], f"{where}.{key}")
    elif isinstance(expected, list):
        assert len(got) == len(expected), where
        for i, (g, e) in enumerate(zip(got, expected, strict=True)):
            _same_figures(g, e, f"{where}[{i}]")
    elif isinstance(expected, float):
        assert got == pytest.approx(expected, rel=1e-9, abs=1e-12), where
    else:
        assert got == expected, where


@pytest.mark.slow
def test_walk_command_with_nmpc_reports_the_library_walk(model, reference, problem):
    done = _walk_cli(2)
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["status"] == "ok" and out["steps_completed"] == 2
    assert out["nmpc"]["fallbacks"] == 0
    # The command walks what walk_nmpc walks here: same design, trajectory, settings
    # and start (the trajectory's first node).
    library = _library_walk(model, reference, problem, 2)
    library.extra["reference"]["file"] = str(TRAJECTORY)
    expected = {"controller": "nmpc", "a_star_deg": -0.6, **plain(library.summary()),
                "warnings": []}
    _same_figures(out, expected)


def _library_walk(model, reference, problem, steps):
    return walk_nmpc(model, nmpc.NmpcController(model, reference, problem=problem), steps)


@pytest.mark.slow
def test_ten_steps_tracked_with_bounded_error(model, reference, problem):
    rep = _library_walk(model, reference, problem, 10)
    assert rep.status == "ok" and rep.steps_completed == 10
    assert rep.speed_mps == pytest.approx(0.3, abs=0.01)
    track = TrackingErrors(**rep.extra["tracking"])
    assert track.max_angle_error_deg < 1.0
    assert rep.extra["nmpc"]["fallbacks"] == 0
    # bounded: the last steps are no worse than the first ones
    per_step = track.per_step_max_angle_error_deg[:10]
    assert max(per_step[5:]) < 2 * max(per_step[:5])


def test_graph_run_refuses_a_trajectory_for_another_design(tmp_path):
    """`uvg-ros run` checks the trajectory against the biped before starting nodes."""
    run = yaml.safe_load((REPO / "config" / "nmpc.yaml").read_text())
    run["/**"]["ros__parameters"]["biped_file"] = str(REPO / "test" / "data" /
                                                      "kneed_test.yaml")
    run["nmpc_controller"]["ros__parameters"]["trajectory_file"] = str(TRAJECTORY)
    path = tmp_path / "other.yaml"
    path.write_text(yaml.safe_dump(run))
    done = subprocess.run([sys.executable, "-m", "uvg_ros.cli", "run", "--params", str(path)],
                          capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 2
    assert "other model parameters" in done.stderr and "Traceback" not in done.stderr


def test_node_refuses_a_trajectory_for_another_design():
    env = rosenv.ros_environment()
    cmd = [sys.executable, "-m", "uvg_ros.ros.nodes.nmpc_controller", "--ros-args",
           "-p", f"biped_file:={REPO / 'test' / 'data' / 'kneed_test.yaml'}",
           "-p", f"trajectory_file:={TRAJECTORY}"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 1
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert lines and lines[-1].startswith("nmpc_controller:")
    assert "other model parameters" in lines[-1] and "Traceback" not in done.stderr


def _run_graph(tmp_path, domain_id, steps):
    bag = tmp_path / "nmpc.mcap"
    return run_stack(REPO / "config" / "nmpc.yaml", steps, bag, domain_id), bag


def _check_graph_equals_library(graph, bag, library, steps):
    assert graph["status"] == "done" and graph["steps"] == steps
    assert graph["controller"] == "nmpc"
    assert library.status == "ok" and library.steps_completed == steps
    # Same model, initial state, 1 kHz hold and NMPC sampling in both; the node sees
    # time as integer ns stamps, the library as float sums (~1e-12 s apart). Since the
    # reference rests the stance knee on its cap the closed loop amplifies
    # rounding: in the library alone, 1e-12 rad/s on one initial rate moves the 2-step
    # speed by 7e-5 (relative), 1e-10 by 3e-4 and changes which SQP updates stop at
    # max_iterations (the convergence test and line search are discrete). Measured
    # graph vs library: 3e-4 over 2 and over 10 steps; 2e-3 allows that, not a
    # different gait.
    assert graph["speed_mps"] == pytest.approx(library.speed_mps, rel=2e-3)
    # see test_run_uvg.py; and the sensitivity above: measured 5.8e-3 over 2 steps
    assert graph["cot"] == pytest.approx(library.cot, rel=1.5e-2)
    reader = BagReader(bag)
    diagnostics = [m for m in reader.messages() if m.topic == "/controller_diagnostics"]
    assert diagnostics and all(d.message.controller == "nmpc" for d in diagnostics)
    assert all(d.message.success for d in diagnostics)
    assert max(d.message.solve_time for d in diagnostics) < 1.0
    assert all(math.isfinite(d.message.tracking_error) for d in diagnostics)


@pytest.mark.slow
def test_graph_run_equals_library_walk(tmp_path, domain_id, model, reference, problem):
    graph, bag = _run_graph(tmp_path, domain_id, 2)
    _check_graph_equals_library(graph, bag, _library_walk(model, reference, problem, 2), 2)


@pytest.mark.slow
def test_graph_run_walks_ten_steps_and_the_bag_analyses(tmp_path, domain_id, model, reference,
                                                        problem):
    graph, bag = _run_graph(tmp_path, domain_id, 10)
    _check_graph_equals_library(graph, bag, _library_walk(model, reference, problem, 10), 10)
    done = subprocess.run([sys.executable, "-m", "uvg_ros.cli", "analyze", str(bag),
                           "--json"], capture_output=True, text=True, timeout=300,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout)
    assert report["missing_topics"] == [] and report["unavailable"] == []
    assert (report["status"], report["steps"], len(report["per_step"])) == ("done", 10, 10)
    # analyze recomputes the COT from the recorded messages with the monitor's own
    # stream code: with every message recorded, the monitor's figure exactly
    assert report["cot"] == report["monitor_cot"] == graph["cot"]
    assert report["monitor_max_abs_diff"] == 0.0
    assert report["speed_mps"] == pytest.approx(graph["speed_mps"], rel=1e-9)
