"""Pushes in the simulator (``Simulator.run(pushes=...)``): no push is the undisturbed
walk, a small push a small change, large ones end the walk the way the physics says."""

from __future__ import annotations

import math

import design_support
import numpy as np
import pytest

from uvg_ros.sim.simulator import SimConfig, Simulator

design, model = design_support.design, design_support.model
STEPS = 6


@pytest.fixture(scope="module")
def uvg(model):
    setup = design_support.uvg_reference_setup(model)
    q0, dq0, stance = setup.initial
    nominal = Simulator(model, 0.0, setup.controller()).run(q0, dq0, stance, STEPS)
    # mid-swing of the third step, off the control period's grid on purpose
    at = nominal.steps[1].time + 0.3 * nominal.steps[2].step_period + 0.0004
    return setup, nominal, at


def walk_pushed(model, setup, pushes):
    q0, dq0, stance = setup.initial
    return Simulator(model, 0.0, setup.controller()).run(q0, dq0, stance, STEPS,
                                                         pushes=pushes)


def test_no_push_is_the_undisturbed_walk_bit_for_bit(model, uvg):
    setup, nominal, at = uvg
    traj = walk_pushed(model, setup, [(at, (0.0, 0.0))])
    np.testing.assert_array_equal(traj.t, nominal.t)
    np.testing.assert_array_equal(traj.q, nominal.q)


@pytest.mark.parametrize("integrator", ["compiled", "scipy"])
def test_push_lands_on_a_period_boundary_and_jumps_the_rates(model, uvg, integrator):
    setup, nominal, at = uvg
    q0, dq0, stance = setup.initial
    traj = Simulator(model, 0.0, setup.controller(), SimConfig(integrator=integrator)).run(
        q0, dq0, stance, 3, pushes=[(at, (1.0, 0.0))])
    assert traj.failure is None and traj.steps_completed == 3
    # the two samples of the push: same time, on the 1 ms grid after `at`
    same = np.flatnonzero(np.diff(traj.t) == 0)
    push_rows = [i for i in same if abs(traj.t[i] - at) < 2e-3]
    assert len(push_rows) == 1
    i = push_rows[0]
    assert traj.t[i] == pytest.approx(math.ceil(at / 1e-3) * 1e-3, abs=1e-9)
    # the positions do not jump, the hip's forward speed does (by about P / M)
    np.testing.assert_array_equal(traj.q[i], traj.q[i + 1])
    jump = traj.dq[i + 1, 0] - traj.dq[i, 0]  # before, after
    assert 0 < jump < 2.0 / model.params.total_mass


def test_large_pushes_end_the_walk_as_the_physics_says(model, uvg):
    setup, _, at = uvg
    # forward: the swing foot is caught behind and strikes the ground behind the stance
    # foot (scuff); backward: the next impact cannot lift the trailing foot
    forward = walk_pushed(model, setup, [(at, (5.0, 0.0))])
    backward = walk_pushed(model, setup, [(at, (-5.0, 0.0))])
    assert forward.failure is not None and forward.failure.kind == "scuff"
    assert backward.failure is not None and backward.failure.kind == "no_liftoff"
    # a downward push presses the stance foot into the ground: survived
    down = walk_pushed(model, setup, [(at, (0.0, -10.0))])
    assert down.failure is None and down.steps_completed == STEPS
