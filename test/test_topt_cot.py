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

import design_support
import numpy as np
import pytest

from uvg_ros.optim.multistart import evaluate_step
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


def test_halving_the_regulariser_moves_the_cot_by_under_2_percent(model, cot_plan):
    half = dataclasses.replace(COT, cot_regulariser=COT.cot_regulariser / 2)
    again = solve_topt(model, half, cot_plan.as_guess())
    assert again.success, status_words(again.status)
    assert again.cot_open_loop == pytest.approx(cot_plan.cot_open_loop, rel=0.02)


def test_the_clearance_floor_holds_on_the_dense_interpolant(model, cot_plan):
    # min_clearance_m: the highest sine floor the plan's interpolant clears, on 20
    # samples per interval; the constraints hold it at 4 per interval, and the foot's
    # height between those is within 0.2 % of the floor (measured: 0.08 %)
    assert cot_plan.min_clearance_m >= (1 - 2e-3) * COT.clearance
