"""UVG law, torso design and level-ground walking.

Physics checks that fail if the law or the walk were wrong: the law annihilates
A (Gamma - u0) along a trajectory, the closed form equals the general null-space
solution, the torso equilibria balance u_c, and the level-ground gait replicates the
passive one at a COT close to sin|a*|.
"""

from __future__ import annotations

import math
from dataclasses import replace

import design_support
import numpy as np
import pytest

from uvg_ros.control.uvg import UvgController, UvgLaw
from uvg_ros.errors import ControllerError, UvgError
from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.poincare import find_gait
from uvg_ros.gait.torso import TorsoCannotBalance, analyze_torso
from uvg_ros.gait.walk import report, uvg_limit_cycle, uvg_setup, walk
from uvg_ros.sim.simulator import SimConfig, Simulator

A_STAR = math.radians(-0.6)


# the active biped (config/biped.yaml) and its model
design, model = design_support.design, design_support.model


@pytest.fixture(scope="module")
def setup(design, model):
    """UVG at a*: the passive gait of the reference model (``setup.gait.model``), the
    law, the torso design and the start."""
    gait = find_passive_gait(passive_model(design), A_STAR)
    return uvg_setup(model, gait)


def _uvg_walk(model, gait, steps):
    """``steps`` level steps of UVG at a* = gait.slope from the passive fixed point."""
    start = uvg_setup(model, gait)
    return report(model, walk(model, start.controller(), start.initial, steps),
                  gait.slope, gait)


@pytest.fixture(scope="module")
def uvg_walk(model, setup):
    # 100 steps: the acceptance run (about a minute on one core)
    return _uvg_walk(model, setup.gait, 100)


def _A(model, q, stance):
    M = model.mass_matrix(q)
    J = model.jacobian(q, stance)
    delta = np.linalg.inv(J.T @ np.linalg.solve(M, J))
    return np.eye(model.n) - J @ delta @ J.T @ np.linalg.inv(M)


def test_law_satisfies_eq7_along_a_walk(setup, uvg_walk):
    law = setup.law
    traj = uvg_walk.trajectory
    worst = 0.0
    for i in range(0, len(traj.t), 97):
        q, stance = traj.q[i][:6], int(traj.stance[i])
        gamma = np.asarray(law.gamma(q)).ravel()
        residual = _A(law.reference, q, stance) @ (gamma - law.u0(q, stance))
        worst = max(worst, float(np.abs(residual).max()))
    # |Gamma| ~ M g sin a* ~ 2.5 N; 1e-10 leaves room for the 6x6 inverses' rounding
    assert worst < 1e-10


def test_closed_form_equals_general_null_space_solution(setup, uvg_walk):
    law = setup.law
    traj = uvg_walk.trajectory
    for i in range(0, len(traj.t), 211):
        q, stance = traj.q[i], int(traj.stance[i])
        # both are solutions of the same 6x6 system; SVD rounding ~1e-12 N m
        assert np.allclose(law.torques(q, stance), law.general_solution(q, stance),
                           atol=1e-9, rtol=0)


def test_law_is_zero_on_the_virtual_slope_itself(setup, uvg_walk):
    # a* = 0: Gamma = 0, so the level-ground law must ask for no torque at all
    law = UvgLaw(setup.gait.model, 0.0)
    q = uvg_walk.trajectory.q[10]
    assert np.abs(law.torques(q, 1)).max() < 1e-12


def test_non_finite_state_is_refused(setup):
    ctrl = UvgController(setup.law)
    q = np.zeros(7)
    q[3] = math.nan
    with pytest.raises(ControllerError, match="non-finite"):
        ctrl.law.torques(q, 1)


def test_law_refuses_the_active_model(model):
    # the law replicates the passive reference (torso mass at the hip): built on the
    # active model its Gamma would carry the torso's gravity
    with pytest.raises(UvgError, match="passive reference"):
        UvgLaw(model, A_STAR)


def test_torso_equilibria_balance_u_c(design, setup):
    t = analyze_torso(design, setup.law, setup.gait)
    capacity = design.torso.mass * design.gravity * design.torso.com
    for theta in (t.theta_stable, t.theta_unstable):
        assert capacity * math.cos(theta) == pytest.approx(t.u_c_mean, rel=1e-12)
    assert -math.pi / 2 < t.theta_stable < 0 < t.theta_unstable  # 4th and 1st quadrants
    # the paper's observation (Fig. 2b): u_c is nearly constant over the cycle
    assert (t.u_c_max - t.u_c_min) < 0.1 * abs(t.u_c_mean)
    assert t.margin == pytest.approx(capacity / max(abs(t.u_c_min), abs(t.u_c_max)))


def test_torso_that_cannot_balance_is_refused_with_the_minimum(design, setup):
    weak = replace(design, torso=replace(design.torso, com=0.005))
    with pytest.raises(TorsoCannotBalance, match=r"need torso.mass \* gravity \* torso.com >"):
        analyze_torso(weak, setup.law, setup.gait)


def test_hundred_level_steps_at_the_cost_of_the_slope(uvg_walk):
    rep = uvg_walk
    assert rep.status == "ok", rep.detail
    assert rep.steps_completed == 100
    # eq. 25 uses |power|, the slope's gravity work is signed: the paper finds the two
    # nearly coincident; 15 % is the bound
    assert rep.cot == pytest.approx(rep.cot_theory, rel=0.15)
    assert -90.0 < rep.torso_deg["min"] <= rep.torso_deg["max"] < 0.0  # 4th quadrant
    # the level-ground gait replicates the slope gait (joint angles, deg)
    assert rep.replication_error_deg < 1.0


def test_level_gait_replicates_passive_speed_and_period(uvg_walk, setup):
    gait = setup.gait
    # same trajectory => same step period and speed (torso motion perturbs it slightly)
    assert uvg_walk.step_period_s == pytest.approx(gait.step_period, rel=0.01)
    assert uvg_walk.speed_mps == pytest.approx(gait.speed, rel=0.01)


def test_without_uvg_the_biped_stops_on_level_ground(model, setup):
    # the control is what sustains the gait: passive on level ground, it runs down
    q0, dq0, stance = setup.initial
    traj = Simulator(model, 0.0, None, SimConfig()).run(q0, dq0, stance, 20)
    assert traj.failure is not None


def _section(model, traj, event):
    """The closed-loop section state just after ``event``, relabelled to leg 1."""
    i = int(np.searchsorted(traj.t, event.time))
    q, dq = traj.q[i], traj.dq[i]
    if event.new_stance == 2:
        q, dq = model.W @ q, model.W @ dq
    return model.reduced_from_state(q, dq)


@pytest.fixture(scope="module")
def limit_cycle(model, setup):
    return uvg_limit_cycle(model, setup)


def test_closed_loop_keeps_the_passive_stability(limit_cycle, setup):
    gait = setup.gait
    # UVG replicates the passive dynamics: the leg modes of the closed loop are the
    # passive gait's (finite differences through 1 kHz zero-order hold: 1e-3)
    closed = sorted(np.abs(limit_cycle.eigenvalues), reverse=True)
    passive = sorted(np.abs(gait.eigenvalues), reverse=True)
    assert limit_cycle.stable
    legs = [e for e in closed if abs(e - 1) > 0.01]  # drop the torso's slow pair
    assert legs[0] == pytest.approx(passive[0], abs=1e-3)
    assert limit_cycle.speed == pytest.approx(gait.speed, rel=0.01)


# Rates only: the angles of a section state are tied to the heelstrike geometry (swing
# foot on the ground), so moving one alone would start from an impossible state.
@pytest.mark.parametrize("offset", [(5, 0.02), (5, -0.02), (7, 0.10)],
                         ids=["stance-rate-up", "stance-rate-down", "swing-rate"])
def test_converges_to_the_limit_cycle_from_off_cycle_starts(model, setup, limit_cycle, offset):
    """Fig. 4: knee and femoral states at each step's onset approach the limit cycle."""
    z = limit_cycle.z.copy()
    index, delta = offset
    z[index] += delta * (abs(z[index]) if index == 5 else 1.0)
    q0, dq0 = model.state_from_reduced(z, 1)
    traj = Simulator(model, 0.0, setup.controller()).run(q0, dq0, 1, 30)
    assert traj.failure is None, traj.failure
    # Fig. 4's states: the knee and femoral angles at each step's onset (rad). The leg
    # modes decay at the passive rate (|eig| 0.58); what remains is the torso's slow
    # mode (|eig| 0.999), which the perturbation excites: ~1e-3 in the rates.
    angles = np.r_[0:4]
    distance = np.array([float(np.abs(_section(model, traj, e) - limit_cycle.z)[angles].max())
                         for e in traj.steps])
    assert distance[-1] < 1e-3
    assert distance[-10:].max() < 0.2 * distance[:3].max()


@pytest.fixture(scope="module")
def range_gaits(setup):
    """Passive gaits at five a* across the stable range, continued from -0.6 deg."""
    gait, passive = setup.gait, setup.gait.model
    gaits, z = {}, gait.z
    for a_deg in (-0.5, -0.4):
        gaits[a_deg] = find_gait(passive, math.radians(a_deg), z)
        z = gaits[a_deg].z
    z = gait.z
    for a_deg in (-0.7, -0.75):
        gaits[a_deg] = find_gait(passive, math.radians(a_deg), z)
        z = gaits[a_deg].z
    gaits[-0.6] = gait
    return gaits


@pytest.mark.parametrize("a_deg", [-0.4, -0.5, -0.6, -0.7, -0.75])
def test_uvg_walks_across_the_passive_range(model, range_gaits, a_deg):
    gait = range_gaits[a_deg]
    assert gait.stable
    rep = _uvg_walk(model, gait, 20)
    assert rep.status == "ok", rep.detail
    # 20 steps are enough for the COT bound here (the 100-step run above checks it long)
    assert rep.cot == pytest.approx(math.sin(abs(gait.slope)), rel=0.15)
    assert rep.torso_deg["max"] < 0.0
