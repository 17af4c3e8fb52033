"""Physics invariants of BipedModel: energy, rolling constraints, constrained
accelerations and the heelstrike impact, each checked against a second computation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from physics_support import (
    COMPASS_GUESS,
    COMPASS_SLOPE,
    angular_momentum,
    compass_model,
    contact_point,
    kinetic_energy,
    knee_position,
    kneed_model,
    pin_arc_model,
    potential_energy,
    pre_impact_state,
    random_stance_state,
)
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from uvg_ros.model.finite import all_finite
from uvg_ros.model.names import HIP, JOINTS, KNEES, STANCE_NORMAL, angle_index, leg_joints
from uvg_ros.sim.simulator import SimConfig, Simulator

MODELS = {"kneed": kneed_model, "pin_arc": pin_arc_model, "compass": compass_model}


def _flat(x):
    return np.asarray(x, dtype=float).ravel()


def _scale(model):
    """m_total g L (J): the standing walker's potential energy, a datum-free scale."""
    p = model.params
    return p.total_mass * p.gravity * p.leg_length


# --------------------------------------------------------------------------- energy
@pytest.mark.parametrize("name", MODELS)
def test_energy_function_matches_independent_kinematics(name):
    model, rng = MODELS[name](), np.random.default_rng(1)
    for leg in (1, 2):
        for _ in range(5):
            q, dq = random_stance_state(model, rng, leg)
            kinetic, potential, _ = (float(v) for v in model.energy(q, dq, -0.03))
            # Both sides are closed-form sums of a few terms: agreement to rounding.
            assert kinetic == pytest.approx(kinetic_energy(model.params, q, dq), rel=1e-12)
            assert potential == pytest.approx(potential_energy(model.params, q, -0.03),
                                              rel=1e-12, abs=1e-12 * _scale(model))
            assert kinetic == pytest.approx(0.5 * dq @ model.mass_matrix(q) @ dq, rel=1e-12)


# Unforced, undamped single stance with the kneecaps disengaged. An unlocked stance knee
# buckles under the hip's weight in ~0.3 s, so the kneed runs start with the stance
# knee extending (it decelerates and flexes again) and stop at 0.25 s; the rigid-legged
# compass gait runs a whole step (0.73 s).
ENERGY_CASES = {
    "kneed": ([0.1, 0.3, -0.25, 0.5, math.pi / 2, -0.8, -2.5, 1.0, 0.0, 0.0], 0.25),
    "pin_arc": ([0.1, 0.3, -0.25, 0.5, -0.8, -2.5, 1.0, 0.0], 0.25),
    "compass": (COMPASS_GUESS, 0.73),
}


@pytest.mark.parametrize("name", ENERGY_CASES)
def test_energy_conserved_in_unforced_single_stance(name):
    model = MODELS[name]()
    z0, horizon = ENERGY_CASES[name]
    slope, u = -0.02, np.zeros(model.n)
    sol = solve_ivp(lambda t, z: _flat(model.rhs[1](z, u, slope)), (0.0, horizon),
                    np.asarray(z0, float), method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True)
    assert sol.status == 0
    energy, kinetic, cap = [], [], []
    for z in sol.sol(np.linspace(0.0, horizon, 200)).T:
        q, dq = model.state_from_reduced(z, 1)
        t_kin, _, t_cap = (float(v) for v in model.energy(q, dq, slope))
        energy.append(model.total_energy(q, dq, slope))
        kinetic.append(t_kin)
        cap.append(t_cap)
    if not model.rigid_knees:
        knees = sol.y[[angle_index(k) for k in KNEES]]
        engage = math.radians(model.params.kneecap.engage_deg)
        assert knees.min() > engage + 0.05, "a kneecap engaged: not an undamped run"
        assert knees.max() < math.radians(model.params.knee.range_deg[1])
        assert max(cap) == 0.0
    scale = _scale(model)
    # Real energy exchange happened (else constancy would prove nothing) ...
    assert np.ptp(kinetic) > 0.01 * scale
    # ... and the total stayed put: 1e-6 is the acceptance bound; the integration error at
    # rtol = atol = 1e-12 is ~1e-11, so any missing or wrong term in M, C or G shows.
    assert np.max(np.abs(np.array(energy) - energy[0])) < 1e-6 * scale


# ----------------------------------------------------------------------- constraints
def _segments(traj):
    """Index arrays of consecutive samples on the same stance leg."""
    breaks = np.flatnonzero(np.diff(traj.stance)) + 1
    return np.split(np.arange(len(traj.t)), breaks)


ROLLING_CASES = {
    # compass gait: two whole steps through an impact and a leg switch
    "compass": (COMPASS_SLOPE, COMPASS_GUESS, 2),
    # kneed fixture (round point-set foot, four-bar knee, torso): one step to heelstrike
    "kneed": (-0.01, [0.05, 0.0, -0.1, 0.6, math.pi / 2, -1.0, 0.0, 3.0, -1.0, 0.0], 1),
}


@pytest.mark.parametrize("name", ROLLING_CASES)
def test_rolling_residual_along_simulated_steps(name):
    model = MODELS[name]()
    slope, z0, steps = ROLLING_CASES[name]
    q0, dq0 = model.state_from_reduced(np.asarray(z0, float), 1, x0=0.3)
    traj = Simulator(model, slope).run(q0, dq0, 1, steps=steps)
    assert traj.steps_completed == steps
    rolled = 0.0
    for idx in _segments(traj):
        leg = int(traj.stance[idx[0]])
        # The stance foot's ground reference is fixed for the whole segment: take it
        # from the segment's first sample and hold every later sample to it.
        x0 = model.contact_x0(traj.q[idx[0]], leg)
        residual = np.array([_flat(model.s[leg](q, x0)) for q in traj.q[idx]])
        # The hip comes from the closure in closed form: the residual is rounding only.
        assert np.abs(residual).max() < 1e-9
        beta = [float(model.events[leg](q)[STANCE_NORMAL]) for q in traj.q[idx]]
        rolled = max(rolled, np.ptp(model.foot.arc_length(np.array(beta))))
    if model.foot.a0 > 0:  # a round foot really rolled, so the x row was exercised
        assert rolled > 0.02


@pytest.mark.parametrize("name", MODELS)
def test_jdot_matches_central_difference_of_j(name):
    model, rng = MODELS[name](), np.random.default_rng(2)
    h = 1e-5
    for leg in (1, 2):
        for _ in range(5):
            q, dq = random_stance_state(model, rng, leg)
            jd = _flat(model.Jdot_dq[leg](q, dq))
            dj = (model.jacobian(q + h * dq, leg) - model.jacobian(q - h * dq, leg)) / (2 * h)
            # Central difference: truncation h^2 |d3J| |dq|^3 ~ 1e-9 plus rounding
            # eps |J| / h ~ 1e-11, against |Jdot dq| of order 1.
            np.testing.assert_allclose(jd, dj.T @ dq, atol=1e-7, rtol=1e-7)
            assert np.abs(jd).max() > 1e-3  # the term is not trivially zero here


@pytest.mark.parametrize("name", MODELS)
def test_constrained_acceleration_is_consistent(name):
    model, rng = MODELS[name](), np.random.default_rng(3)
    slope = -0.03
    for leg in (1, 2):
        for _ in range(4):
            q, dq = random_stance_state(model, rng, leg)
            u = rng.normal(0.0, 5.0, model.n)
            qdd, lam = (_flat(v) for v in model.dynamics[leg](q, dq, u, slope))
            J = model.jacobian(q, leg)
            jd = _flat(model.Jdot_dq[leg](q, dq))
            # d/dt (J^T dq) = 0 along the motion; 1e-9 leaves room for the KKT solve's
            # rounding with |qdd| up to ~1e3.
            np.testing.assert_allclose(J.T @ qdd + jd, 0.0, atol=1e-9)
            if not model.rigid_knees:  # M is invertible: eq. (3) for lambda, eq. (15)
                M, Minv = model.mass_matrix(q), np.linalg.inv(model.mass_matrix(q))
                bias = _flat(model.C(q, dq)) + model.gravity(q, slope) - u
                lam_ref = np.linalg.solve(J.T @ Minv @ J, J.T @ Minv @ bias - jd)
                np.testing.assert_allclose(lam, lam_ref, rtol=1e-8, atol=1e-8)
                np.testing.assert_allclose(M @ qdd, J @ lam - bias, rtol=1e-8, atol=1e-8)
            # The reduced right-hand side is the same dynamics in minimal coordinates:
            # its angle accelerations equal the full ones, and the hip acceleration equals
            # d/dt of the reconstructed hip velocity along the reduced flow.
            z = model.reduced_from_state(q, dq)
            dz = _flat(model.rhs[leg](z, u, slope))
            np.testing.assert_allclose(dz[model.n_angles:], qdd[JOINTS], rtol=1e-10, atol=1e-10)
            h = 1e-5
            dq_fwd = _flat(model.reconstruct[leg](z + h * dz)[1])
            dq_bwd = _flat(model.reconstruct[leg](z - h * dz)[1])
            # central difference along the flow: O(h^2 |d3 z|) ~ 1e-8 on |qdd| ~ 1-100
            np.testing.assert_allclose((dq_fwd - dq_bwd)[HIP] / (2 * h), qdd[HIP],
                                       rtol=1e-6, atol=1e-6)


# ---------------------------------------------------------------------------- impact
IMPACT_CASES = {
    "compass": (COMPASS_SLOPE, COMPASS_GUESS),
    "kneed": (-0.01, [0.05, 0.0, -0.1, 0.6, math.pi / 2, -1.0, 0.0, 3.0, -1.0, 0.0]),
}


@pytest.fixture(scope="module", params=list(IMPACT_CASES))
def heelstrike(request):
    """(model, q-, dq-, q recorded at the event, dq+ recorded) at a simulated heelstrike."""
    model = MODELS[request.param]()
    slope, z0 = IMPACT_CASES[request.param]
    q0, dq0 = model.state_from_reduced(np.asarray(z0, float), 1, x0=-0.2)
    sim = Simulator(model, slope, config=SimConfig(rtol=1e-11, atol=1e-12))
    return (model, *pre_impact_state(sim, q0, dq0))


def _impact_checks(model, q, dq_minus, dq_plus, new_leg):
    J = model.jacobian(q, new_leg)
    # The ground pushes: the new contact's normal impulse (rows [tangential, normal])
    # is compressive.
    assert _flat(model.impact[new_leg](q, dq_minus)[1])[1] > 0
    # Post-impact velocity satisfies the new stance constraint (a linear solve: 1e-10).
    np.testing.assert_allclose(J.T @ dq_plus, 0.0, atol=1e-10)
    kin_minus = kinetic_energy(model.params, q, dq_minus)
    kin_plus = kinetic_energy(model.params, q, dq_plus)
    assert kin_plus < kin_minus  # a plastic impact dissipates
    # Angular momentum about the new contact point: the contact impulse has no moment
    # about it, knee and cap impulses are internal. Linear in dq, so equal to rounding.
    point = contact_point(model, q, new_leg)
    h_minus = angular_momentum(model.params, q, dq_minus, point)
    h_plus = angular_momentum(model.params, q, dq_plus, point)
    assert h_plus == pytest.approx(h_minus, rel=1e-10, abs=1e-12)
    return kin_minus - kin_plus


def test_heelstrike_state_has_the_swing_foot_on_the_ground(heelstrike):
    model, q, dq_minus, q_event, _ = heelstrike
    point = contact_point(model, q, 2)
    assert abs(point[1]) < 1e-9  # event located to the integrator's tolerance
    assert point[0] > contact_point(model, q, 1)[0]  # in front of the stance foot
    np.testing.assert_allclose(q, q_event, atol=1e-8)
    # the old stance foot is still on the ground and the old constraint holds
    np.testing.assert_allclose(model.jacobian(q, 1).T @ dq_minus, 0.0, atol=1e-10)


def test_the_stick_figure_is_the_models_kinematics(heelstrike):
    """biped_sim's markers and the report's figures draw ``stick_points``: hip, knee and
    lowest foot point of each leg, here against the independent kinematics at a
    heelstrike (both feet on the ground: a foot point of the wrong leg or frame shows)."""
    from uvg_ros.model.stick import stick_points

    model, q, *_ = heelstrike
    parts = stick_points(model, q)
    for leg in (1, 2):
        hip, knee, foot = parts[f"leg{leg}"]
        np.testing.assert_array_equal(hip, q[HIP])
        np.testing.assert_allclose(knee, knee_position(model.params, q, leg), atol=1e-12)
        np.testing.assert_allclose(foot, contact_point(model, q, leg), atol=1e-9)
        assert abs(foot[1]) < 1e-9  # on the ground


def test_impact_map_constraint_energy_and_momentum(heelstrike):
    model, q, dq_minus, _, _ = heelstrike
    dq_plus = _flat(model.impact[2](q, dq_minus)[0])
    loss = _impact_checks(model, q, dq_minus, dq_plus, 2)
    assert loss > 1e-3 * kinetic_energy(model.params, q, dq_minus)


def test_simulator_applies_the_heelstrike_impact(heelstrike):
    """The post-impact velocity the simulator recorded obeys the same laws (with any
    kneecap locked during the impact) and is what model.heelstrike gives."""
    model, q, dq_minus, _, dq_recorded = heelstrike
    dq_plus, _ = model.heelstrike(q, dq_minus, 2)
    _impact_checks(model, q, dq_minus, dq_plus, 2)
    # the simulator's pre-impact state differs from ours by the event tolerance only
    np.testing.assert_allclose(dq_recorded, dq_plus, atol=1e-6)


def test_kneecap_locking_impact_keeps_the_laws():
    """Heelstrike while the trailing knee extends onto its cap: locking it as a rigid stop
    is still a plastic impact (constraint, energy, momentum), and the locked knee stops
    instead of being driven into hyperextension as the unlocked impact would."""
    model = kneed_model()
    z = np.array([-0.25, 0.0, 0.3, 0.0, 1.4, -1.2, -1.0, -0.5, 0.0, 0.0])

    swing_femur = angle_index(leg_joints(2)[0])
    trailing_knee = leg_joints(1)[1]

    def swing_height(th2f):
        z[swing_femur] = th2f
        return contact_point(model, model.state_from_reduced(z, 1)[0], 2)[1]

    z[swing_femur] = brentq(swing_height, 0.0, 0.6, xtol=1e-14)  # leg 2's foot on the ground
    q, dq = model.state_from_reduced(z, 1)
    assert abs(contact_point(model, q, 2)[1]) < 1e-12
    assert (model.jacobian(q, 2).T @ dq)[1] < 0  # the swing foot is coming down
    dq_plus, _ = model.heelstrike(q, dq, 2, lock_kneecaps=True)
    _impact_checks(model, q, dq, dq_plus, 2)
    unlocked = _flat(model.impact[2](q, dq)[0])
    assert unlocked[trailing_knee] < -0.1  # without the stop it would hyperextend
    assert dq_plus[trailing_knee] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("where", [0, 3, 6])
def test_all_finite_finds_a_nonfinite_value_anywhere(bad, where):
    x = np.linspace(-1.0, 1.0, 7)
    assert all_finite(x)
    x[where] = bad
    assert not all_finite(x)


def test_all_finite_accepts_finite_values_whose_square_overflows():
    """x . x overflows to inf above ~1e154: the elementwise check decides then."""
    x = np.array([1e200, -3e250, 0.5])
    with np.errstate(over="ignore"):  # the dot product's overflow, expected here
        assert all_finite(x)
        x[1] = math.inf
        assert not all_finite(x)
