"""Uneven ground (``sim.terrain``): flat patches are flat ground, a patch's height is
where the swing foot strikes it, the hip does not jump at that impact, and a patch the
foot cannot clear at its edge trips it."""

from __future__ import annotations

import design_support
import numpy as np
import pytest

from uvg_ros.errors import UvgError
from uvg_ros.sim.simulator import Simulator
from uvg_ros.sim.terrain import Terrain

design, model = design_support.design, design_support.model
STEPS = 5


@pytest.fixture(scope="module")
def uvg(model):
    setup = design_support.uvg_reference_setup(model)
    q0, dq0, stance = setup.initial
    nominal = Simulator(model, 0.0, setup.controller()).run(q0, dq0, stance, STEPS)
    return setup, nominal, nominal.steps[2].step_length


def walk_on(model, setup, terrain, steps=STEPS):
    q0, dq0, stance = setup.initial
    return Simulator(model, 0.0, setup.controller(), terrain=terrain).run(q0, dq0, stance,
                                                                         steps)


def test_flat_patches_are_flat_ground(model, uvg):
    setup, nominal, step_length = uvg
    traj = walk_on(model, setup, Terrain((0.0, 0.0), step_length))
    assert traj.steps_completed == STEPS
    # the edges split the integration (a few more samples), nothing else
    assert [e.time for e in traj.steps] == pytest.approx([e.time for e in nominal.steps],
                                                         abs=1e-9)
    np.testing.assert_allclose(traj.final.q, nominal.final.q, atol=1e-9)


@pytest.mark.parametrize("height", [0.0005, -0.005])
def test_the_foot_strikes_the_patch_at_its_height(model, uvg, height):
    setup, _, step_length = uvg
    traj = walk_on(model, setup, Terrain((0.0, 0.0, height), step_length), steps=4)
    strike = traj.steps[2]
    rows = np.flatnonzero(traj.t == strike.time)
    assert len(rows) == 2  # before and after the impact
    before, after = rows
    foot = np.ravel(model.fast_kinematics[("foot_point", strike.new_stance)](traj.q[after]))
    # the guard locates the crossing of the patch's height (to the event's root finding)
    assert foot[1] == pytest.approx(height, abs=1e-9)
    # positions do not jump at an impact: the hip's height is continuous through it
    assert traj.q[after, 1] == pytest.approx(traj.q[before, 1], abs=1e-12)
    # and the stance that follows reports heights above the start's patch: its first
    # sample, 1 ms on, is where the hip was (it moves ~0.1 mm in 1 ms), not `height` off
    assert traj.q[after + 1, 1] == pytest.approx(traj.q[after, 1], abs=1e-3)


def test_a_patch_too_high_at_its_edge_trips_the_foot(model, uvg):
    # a 1 cm step up: the leading foot lands on it (it comes down from above), then the
    # trailing foot, lifting off 1 cm lower, cannot clear the riser behind the stance foot
    setup, _, step_length = uvg
    traj = walk_on(model, setup, Terrain((0.0, 0.0, 0.01), step_length))
    assert traj.failure is not None and traj.failure.kind == "scuff"
    assert "tripped on the edge of a 10.0 mm step up" in traj.failure.detail
    assert traj.steps_completed == 3


def test_random_terrain_is_seeded_and_starts_flat():
    a = Terrain.random(0.002, 10, seed=4, step_length=0.2, flat_first=3)
    assert a == Terrain.random(0.002, 10, seed=4, step_length=0.2, flat_first=3)
    assert a.heights[:3] == (0.0, 0.0, 0.0) and max(abs(h) for h in a.heights) <= 0.002
    assert a.height(0) == 0.0 and a.height(50) == a.heights[-1]
    with pytest.raises(UvgError, match="step_length"):
        Terrain((0.0,), 0.0)
