"""TOPT's cot objective (eq. 25 itself, ``problem.cot_cost``) and the clearance floor on
the plan's interpolant: the objective's work equals the plan's dense eq. 25 (``verify.
open_loop_cot``, metrics.cot's power and trapezoid on 20 samples per interval) on the
committed plan and on a solved one; torque spikes where the nodes' rates are zero do not
hide from it; the regulariser barely moves the optimum; the floor holds between nodes.

One N = 20 cot solve at 0.3 m/s from the committed N = 40 effort plan (about a minute on
two shared cores), without the cap schedule's search (test_topt.py tests the search).
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import design_support
import numpy as np
import pytest
from design_support import DESIGN, TRAJECTORY

from uvg_ros.model import relabel
from uvg_ros.model.names import JOINTS, KNEES
from uvg_ros.optim import trajectory_file
from uvg_ros.optim.multistart import AUDIT_TOLERANCE, evaluate_step
from uvg_ros.optim.solution import ToptSettings, status_words
from uvg_ros.optim.solve import _solution, solve_topt
from uvg_ros.optim.verify import open_loop_cot

design, model, reference = (design_support.design, design_support.model,
                            design_support.reference)

COT = ToptSettings(speed=0.3, passes=(20,), objective="cot")


@pytest.fixture(scope="module")
def cot_plan(model, reference):
    return solve_topt(model, COT, reference.as_guess())


def objective_cot(model, plan, settings=COT) -> float:
    """The cot objective's own eq. 25 (its quadrature of p+ + p-) at ``plan``."""
    return evaluate_step(model, dataclasses.replace(settings, passes=(plan.N,)),
                         plan.as_guess(), plan.N)["cot_objective"]


def test_the_objective_is_the_plans_eq25_on_the_committed_plan(model, reference):
    # a smooth effort optimum: Simpson on 4 samples per interval against the trapezoid
    # on 20; both resolve it to ~1e-4
    assert objective_cot(model, reference) == pytest.approx(reference.cot_open_loop,
                                                            rel=1e-3)


def test_cot_solve_reports_the_cot_verify_measures(model, cot_plan):
    assert cot_plan.success, status_words(cot_plan.status)
    assert cot_plan.settings.objective == "cot"
    # the objective's quadrature against verify's dense one (the acceptance's 1 %)
    assert cot_plan.cot_objective == pytest.approx(cot_plan.cot_open_loop, rel=0.01)
    assert cot_plan.cot_open_loop == pytest.approx(open_loop_cot(model, cot_plan, 100),
                                                   rel=0.01)
    # cost = (work + eps effort) / (M g d): the eq. 25 part plus a small regulariser
    assert cot_plan.cot_objective < cot_plan.cost < 1.05 * cot_plan.cot_objective


def test_the_cot_optimum_costs_less_eq25_than_the_effort_optimum(cot_plan, reference):
    # the same speed, floor and model; the effort plan is a feasible start of the cot
    # problem, so its eq. 25 bounds the cot optimum's from above
    assert cot_plan.cot_open_loop < 0.8 * reference.cot_open_loop


def test_torque_spikes_at_zero_rate_nodes_cost_their_true_cot(model, reference):
    # the knee motor of the swing leg: its rate zero at every node, its torque +-20 N m
    # alternating from node to node; between nodes the interpolant's rate is not zero
    z, u = reference.z.copy(), reference.u.copy()
    z[8, :] = 0.0                          # leg2_knee_rate
    u[3, :] = 20.0 * (-1.0) ** np.arange(reference.N + 1)
    spiky = _solution(model, COT, reference.period, z, u, 0.0, "made up", 0.0,
                      reference.cap)
    spiky.locks = reference.locks
    true = open_loop_cot(model, spiky, 200)
    rates = np.array([model.joint_rates(np.asarray(model.reconstruct[1](zk)[1]).ravel())
                      for zk in z.T])
    nodes_only = np.abs(u.T * rates).sum() * reference.period / reference.N
    p = model.params
    distance = reference.speed * reference.period
    assert nodes_only / (p.total_mass * p.gravity * distance) < 0.1 * true
    assert objective_cot(model, spiky) == pytest.approx(true, rel=0.02)


def test_halving_the_regulariser_moves_the_cot_by_under_2_percent(model, reference,
                                                                  cot_plan):
    # from the same start as cot_plan (from cot_plan itself IPOPT may walk to another
    # local optimum: 2.5 % higher, measured)
    half = dataclasses.replace(COT, cot_regulariser=COT.cot_regulariser / 2)
    again = solve_topt(model, half, reference.as_guess())
    assert again.success, status_words(again.status)
    assert again.cot_open_loop == pytest.approx(cot_plan.cot_open_loop, rel=0.02)


def test_the_clearance_floor_holds_on_the_dense_interpolant(model, cot_plan):
    # min_clearance_m: the highest sine floor the plan's interpolant clears, on 20
    # samples per interval; the constraints hold it at 4 per interval, and the foot's
    # height between those is within 0.2 % of the floor (measured: 0.08 %)
    assert cot_plan.min_clearance_m >= (1 - 2e-3) * COT.clearance


# ------------------------------------------------------------------ knee strike at T
@pytest.fixture(scope="module")
def struck(model, reference):
    """Effort at N = 20 from the committed plan with the swing knee free at every
    interior node (its first node on the cap is N): (struck plan, soft-landing plan)."""
    locks = np.array(reference.locks, bool)
    locks[1, 1:-1] = False
    seed = dataclasses.replace(reference.as_guess(), locks=locks)
    plans = []
    for strike in (True, False):
        settings = ToptSettings(speed=0.3, passes=(20,), knee_strike=strike)
        plans.append(solve_topt(model, settings, seed))
    return plans


def test_a_struck_knee_is_locked_by_the_simulators_impact(model, struck):
    plan, soft = struck
    assert plan.success and soft.success
    knee_rate = plan.z[8, -1]                    # leg2_knee_rate at T, before the impact
    assert knee_rate < -0.1                      # it strikes the cap, it does not land
    assert abs(soft.z[8, -1]) < 1e-8             # held to rest without the strike
    # the plan's next step starts where the simulator's own impact (model.heelstrike,
    # which locks a knee on its cap when the lock pushes) takes its last state: the
    # struck knee stopped in the impact, its loss in the energy audit
    q, dq = (np.asarray(v).ravel() for v in model.reconstruct[1](plan.z[:, -1]))
    dq_plus = model.heelstrike(q, dq, 2, lock_kneecaps=True)[0]
    assert dq_plus[KNEES[1]] == pytest.approx(0.0, abs=1e-12)
    z_plus = relabel.minimal(model.n_angles) @ np.concatenate([q[JOINTS], dq_plus[JOINTS]])
    assert np.max(np.abs(plan.z[:, 0] - z_plus)) < 1e-8
    assert plan.energy_audit["residual_rel"] < 0.01
    # a relaxation of the soft landing: never dearer
    assert plan.cost <= soft.cost * (1 + 1e-6)


def test_cli_cot_solve_reports_and_writes_the_figures(tmp_path, design):
    """`uvg-ros topt --objective cot --clearance M --json`: the report and the file carry
    the objective, eq. 25 open loop, the clearance and the energy audit."""
    out = tmp_path / "t.json"
    cmd = [sys.executable, "-m", "uvg_ros.cli", "topt", "--params", str(DESIGN),
           "--speed", "0.3", "--objective", "cot", "--clearance", "0.001",
           "--guess", str(TRAJECTORY), "--no-uvg-check", "--passes", "20",
           "--no-schedule-search", "--no-check", "--json", "-o", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["objective"] == "cot" and report["cot_regulariser"] == 1e-3
    # N = 20 under a 1 mm floor: 0.5 % below it between the samples (0.03 % at N = 40)
    assert report["min_clearance_m"] >= (1 - 1e-2) * 0.001
    assert report["energy_audit_residual"] <= AUDIT_TOLERANCE
    assert report["cot_objective"] == pytest.approx(report["cot_open_loop"], rel=0.01)
    sol = trajectory_file.load(out, design)
    assert sol.settings.objective == "cot" and sol.settings.clearance == 0.001
    assert sol.cot_open_loop == report["cot_open_loop"]
    assert sol.min_clearance_m == report["min_clearance_m"]


def test_cli_refuses_an_unknown_objective(tmp_path):
    cmd = [sys.executable, "-m", "uvg_ros.cli", "topt", "--params", str(DESIGN),
           "--speed", "0.3", "--objective", "work", "-o", str(tmp_path / "t.json")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 2 and "objective" in done.stderr
    assert not (tmp_path / "t.json").exists()
