"""A push at the hip (``model.push``): linear momentum and angular momentum about the
stance foot change exactly by what the push and the ground give, the foot stays put,
and a push of zero changes nothing."""

from __future__ import annotations

import math

import casadi as ca
import design_support
import numpy as np
import pytest

from uvg_ros.cli.topt import _uvg_walk
from uvg_ros.errors import UvgError
from uvg_ros.model.push import hip_push, impulse_at

design, model = design_support.design, design_support.model


@pytest.fixture(scope="module")
def mid_swing(model):
    traj = _uvg_walk(model, math.radians(-0.6), 2).trajectory
    i = len(traj.t) // 3
    return traj.q[i], traj.dq[i], int(traj.stance[i])


def momenta(model):
    """Linear momentum (x, y) and the bodies' positions' Jacobians, built from the
    bodies themselves (not from the mass matrix the push solves with)."""
    q, dq = ca.SX.sym("q", model.n), ca.SX.sym("dq", model.n)
    bodies, _, _ = model._bodies(q)
    linear = sum(m * ca.jtimes(ca.vertcat(*pos), q, dq) for m, _, pos, _ in bodies)
    # angular momentum about the origin: sum m (r x v) + I w
    angular = 0
    for m, inertia, pos, angle in bodies:
        r = ca.vertcat(*pos)
        v = ca.jtimes(r, q, dq)
        angular += m * (r[0] * v[1] - r[1] * v[0])
        if angle is not None:
            angular += inertia * ca.jtimes(angle, q, dq)
    return ca.Function("momenta", [q, dq], [linear, angular])


@pytest.mark.parametrize("push", [(5.0, 0.0), (0.0, 5.0), (-3.0, 2.0), (0.0, -4.0)])
def test_momentum_changes_by_the_push_and_the_ground(model, mid_swing, push):
    q, dq, stance = mid_swing
    out = hip_push(model, q, dq, stance, push)
    f = momenta(model)
    (p0, l0), (p1, l1) = f(q, dq), f(q, out.dq)
    # linear: the push plus the ground's impulse, nothing else acts in the instant
    np.testing.assert_allclose(np.ravel(p1 - p0), np.add(push, out.ground_impulse),
                               atol=1e-9)
    # angular about the stance foot's contact point: only the push has a moment there
    contact = np.ravel(model.fast_kinematics[("foot_point", stance)](q))[:2]
    # L about the origin changes by r_hip x P + r_contact x ground
    expected = (q[0] * push[1] - q[1] * push[0]
                + contact[0] * out.ground_impulse[1] - contact[1] * out.ground_impulse[0])
    assert float(l1 - l0) == pytest.approx(expected, abs=1e-9)
    # the stance foot does not slip or sink
    np.testing.assert_allclose(model.jacobian(q, stance).T @ out.dq, 0.0, atol=1e-12)


def test_zero_push_changes_nothing(model, mid_swing):
    q, dq, stance = mid_swing
    out = hip_push(model, q, dq, stance, (0.0, 0.0))
    np.testing.assert_allclose(out.dq, dq, atol=1e-12)
    assert out.energy_change_j == pytest.approx(0.0, abs=1e-12)


def test_impulse_directions_and_bad_pushes():
    np.testing.assert_allclose(impulse_at(2.0, 90.0), [0.0, 2.0], atol=1e-15)
    np.testing.assert_allclose(impulse_at(2.0, 180.0), [-2.0, 0.0], atol=1e-15)
    with pytest.raises(UvgError, match="finite"):
        hip_push(None, np.zeros(7), np.zeros(7), 1, (math.nan, 0.0))
