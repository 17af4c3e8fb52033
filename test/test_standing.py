"""Standing: the static double-support state, checked by Newton's laws written apart
from the model, and held for a second by the double-support simulation.
"""

from __future__ import annotations

import math

import design_support
import numpy as np
import pytest
from physics_support import bodies

from uvg_ros.control.uvg import UvgSettings
from uvg_ros.gait import standing as standing_mod
from uvg_ros.gait.standing import FRICTION_COEFFICIENT, TORQUE_LIMIT, standing_state
from uvg_ros.model.names import TORSO
from uvg_ros.sim.double_support import DoubleSupport

design, model = design_support.design, design_support.model
A_STAR = math.radians(-0.6)


@pytest.fixture(scope="module")
def standing(model):
    return standing_state(model, A_STAR, UvgSettings(torso_damping=1.0))


def test_standing_is_static(standing):
    """Zero accelerations under the holding torques with both feet constrained, both
    normal forces positive, friction inside the cone, torques within the limit."""
    assert np.max(np.abs(standing.qdd)) < standing_mod.STATIC_TOLERANCE
    assert standing.forces[1] > 0 and standing.forces[3] > 0
    assert max(standing.friction_ratios()) < FRICTION_COEFFICIENT
    assert np.max(np.abs(standing.torques)) < TORQUE_LIMIT


def test_forces_balance_the_weight(design, model, standing):
    """Newton and Euler from the bodies alone (physics_support): the normal forces carry
    the whole weight, the tangential ones cancel, and the moment of gravity about foot
    1's contact is foot 2's normal force times the feet's distance."""
    q = standing.q
    weight = sum(m for m, *_ in bodies(design, q)) * design.gravity
    t1, n1, t2, n2 = standing.forces
    # forces of ~130 N from a 7x8 least squares: 1e-9 relative
    assert n1 + n2 == pytest.approx(weight, rel=1e-9)
    assert t1 + t2 == pytest.approx(0.0, abs=1e-8)
    x1 = float(np.asarray(model.foot_point[1](q)).ravel()[0])
    x2 = float(np.asarray(model.foot_point[2](q)).ravel()[0])
    moment = sum(m * design.gravity * (p[0] - x1) for m, _, p, _ in bodies(design, q))
    assert n2 * (x2 - x1) == pytest.approx(moment, rel=1e-8)


def test_torso_held_by_the_hip_motors(design, standing):
    """The torso's gravity torque m_c g r_c cos(th_c) is the hip motors' reaction
    -(tau_1f + tau_2f) (eq. 13), at the torso's UVG equilibrium angle (4th quadrant)."""
    th_c = standing.q[TORSO]
    assert -math.pi / 2 < th_c < 0
    torso = design.torso
    gravity_torque = torso.mass * design.gravity * torso.com * math.cos(th_c)
    assert -(standing.torques[0] + standing.torques[2]) == pytest.approx(gravity_torque,
                                                                        rel=1e-9)


def test_standing_stays_put_for_a_second(model, standing):
    """The double-support simulation under the holding torques: no event in 1 s and
    the state moves by less than 1e-9 (rounding of the KKT solve, integrated)."""
    run = DoubleSupport(model, standing.x0, standing.torques).run(standing.q, standing.dq,
                                                                  1.0)
    assert run.event is None and run.t[-1] == pytest.approx(1.0)
    assert np.max(np.abs(run.q - standing.q)) < 1e-9
    assert np.max(np.abs(run.dq)) < 1e-8
    assert run.drift < 1e-9


def test_unloading_a_foot_lifts_it(model, standing):
    """A knee torque ramped on leg 2 (flexing it, 30 N m/s) unloads foot 2: the run
    ends at liftoff_2 with that normal force zero, foot 1 carrying the weight; with
    friction watched (mu 0.6) the same foot slips first, still pushing sideways."""
    def ramped(t, q, dq):
        return standing.torques + np.array([0.0, 0.0, 0.0, 30.0 * t])

    free = DoubleSupport(model, standing.x0, ramped, mu=None).run(standing.q, standing.dq,
                                                                  1.0)
    assert free.event == "liftoff_2"
    assert abs(free.forces[-1][3]) < 1e-6 and free.forces[-1][1] > 200
    assert np.all(free.forces[:-1, 3] > 0)
    watched = DoubleSupport(model, standing.x0, ramped).run(standing.q, standing.dq, 1.0)
    assert watched.event == "slip_2" and watched.t[-1] < free.t[-1]


def test_double_support_is_single_stance_plus_the_other_foot(model, standing):
    """The two dynamics forms agree: at the lift-off state (foot 2 unloaded normally,
    still pushing sideways) the simulator's single-stance right-hand side on foot 1,
    with foot 2's contact force added as an external force J_2 lam_2, gives the
    double-support accelerations and foot 1's force."""
    def ramped(t, q, dq):
        return standing.torques + np.array([0.0, 0.0, 0.0, 30.0 * t])

    run = DoubleSupport(model, standing.x0, ramped, mu=None).run(standing.q, standing.dq,
                                                                 1.0)
    q, dq, stance, x0 = run.single_stance_start(standing.x0)
    assert stance == 1 and x0 == standing.x0[0]
    torques = ramped(run.t[-1], q, dq)
    qdd, lam = DoubleSupport(model, standing.x0, torques).accelerations(run.t[-1], q, dq)
    assert abs(lam[3]) < 1e-6 and abs(lam[2]) > 1.0  # unloaded, still sideways
    z = model.reduced_from_state(q, dq)
    u = model.actuation @ torques + model.jacobian(q, 2) @ lam[2:]
    dz = np.asarray(model.rhs[1](z, u, 0.0), float).ravel()
    single = np.asarray(model.grf[1](z, u, 0.0), float).ravel()
    # two derivations of the same accelerations (~100 rad/s^2): rounding only
    assert np.allclose(dz[model.n_angles:], qdd[2:], rtol=1e-9, atol=1e-8)
    assert np.allclose(single, lam[:2], rtol=1e-9, atol=1e-8)
