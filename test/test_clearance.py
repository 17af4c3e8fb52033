"""The shared swing-foot clearance (``metrics.clearance``): the highest sine floor a
gait clears, from the model's own foot contour, the same figure for a simulated walk
(per step, either leg in stance) and for the same step as minimal states."""

from __future__ import annotations

import math

import design_support
import numpy as np
import pytest

from uvg_ros.cli.topt import _uvg_walk
from uvg_ros.metrics.clearance import (
    floor_ratio,
    minimal_step_clearance,
    swing_heights,
    trajectory_clearances,
)
from uvg_ros.optim.guess import guess_from_trajectory

design, model = design_support.design, design_support.model


def test_floor_ratio_is_the_highest_sine_floor_cleared():
    t = np.linspace(0.0, 0.6, 601)
    phase = t / 0.6
    # a foot exactly on a 3 mm sine floor, 2 cm higher away from a point at phase 0.3
    heights = 0.003 * np.sin(math.pi * phase) + 0.02 * (phase - 0.3) ** 2
    clearance, where = floor_ratio(t, heights)
    assert clearance == pytest.approx(0.003, rel=1e-9)
    assert where == pytest.approx(0.3, abs=1e-9)
    # a foot that dips below the ground has a negative clearance
    assert floor_ratio(t, heights - 0.01)[0] < 0


@pytest.fixture(scope="module")
def uvg_walk(model):
    return _uvg_walk(model, math.radians(-0.6), 4).trajectory


def test_swing_foot_height_is_zero_at_heelstrike_and_positive_in_swing(model, uvg_walk):
    traj = uvg_walk
    step = traj.steps[1]
    # the state at the heelstrike (its angles do not jump): the guard fired there, the
    # old stance leg's swing foot on the ground
    at = np.flatnonzero(np.isclose(traj.t, step.time, rtol=0, atol=1e-12))
    assert abs(swing_heights(model, traj.q[at[:1]], 3 - step.new_stance)[0]) < 1e-9
    clearances = trajectory_clearances(model, traj, 1)
    assert len(clearances) == len(traj.steps) - 1
    # UVG's swing foot passes above the ground, close to it (a few mm at most)
    assert all(0 < c < 0.02 for c in clearances)


def test_walk_and_minimal_states_give_the_same_clearance(model, uvg_walk):
    # the last step, as the simulator recorded it (either leg in stance) and as the
    # relabelled leg-1 minimal states TOPT sees
    last = trajectory_clearances(model, uvg_walk)[-1]
    guess = guess_from_trajectory(model, uvg_walk)
    assert minimal_step_clearance(model, guess.times, guess.states,
                                  guess.period) == pytest.approx(
        last, rel=1e-6)
