"""Per-phase metrics (``metrics.phases``): eq. 25 per phase, phases that add up to the
run, and the COT of a phase equal to the walk's own over the same steps."""

from __future__ import annotations

import math

import design_support
import numpy as np
import pytest

from uvg_ros.cli.topt import _uvg_walk
from uvg_ros.control.modes import Phase
from uvg_ros.metrics.cot import trajectory_cot
from uvg_ros.metrics.phases import phase_metrics, trajectory_phases

design, model = design_support.design, design_support.model


def test_hand_case_constant_power_and_a_standing_phase():
    # 1 s standing (no motion, torque held), then 2 s at 0.5 m/s with |tau w| = 3 W on
    # motor 0 and -1 W (negative work counts as work) on motor 2
    t = np.linspace(0.0, 3.0, 3001)
    tau = np.zeros((t.size, 4))
    omega = np.zeros_like(tau)
    tau[:, 1] = 7.0  # a knee held against gravity: torque, no power
    moving = t > 1.0 + 1e-9
    tau[moving, 0], omega[moving, 0] = 1.5, 2.0
    tau[moving, 2], omega[moving, 2] = -0.5, 2.0
    hip_x = np.where(moving, 0.5 * (t - 1.0), 0.0)
    phases = [Phase("standing", 0.0, 0, 0.0, 1.0, 0), Phase("steady", 1.0, 0, 0.5, 3.0, 4),
              Phase("stopping", 3.0, 4, 0.0)]  # still open: left out
    mass, g = 10.0, 9.81
    standing, steady = phase_metrics(t, tau, omega, hip_x, phases, mass, g)
    assert standing.energy_j == pytest.approx(0.0, abs=1e-12)
    assert math.isnan(standing.cot) and standing.distance_m == 0.0
    assert standing.peak_torque_nm == (0.0, 7.0, 0.0, 0.0)
    # 4 W for 2 s over 1 m, less the trapezoid's first interval, which ramps from the
    # standing sample at t = 1 (0 W) to 4 W: 8 - 0.5 * 4 * 1 ms
    assert steady.energy_j == pytest.approx(7.998, rel=1e-12)
    assert steady.distance_m == pytest.approx(1.0, rel=1e-12)
    assert steady.cot == pytest.approx(7.998 / (mass * g * 1.0), rel=1e-12)
    assert steady.mean_speed == pytest.approx(0.5) and steady.steps == 4
    assert steady.peak_torque_nm == (1.5, 7.0, 0.5, 0.0)


@pytest.fixture(scope="module")
def walk(model):
    return _uvg_walk(model, math.radians(-0.6), 6).trajectory


def test_phases_at_heelstrikes_add_up_to_the_walk(model, walk):
    times = [walk.t[0]] + [e.time for e in walk.steps]
    phases = [Phase("change", times[0], 0, 0.3, times[2], 2),
              Phase("steady", times[2], 2, 0.3, times[-1], len(walk.steps))]
    first, second = trajectory_phases(model, walk, phases)
    whole = trajectory_cot(model, walk)
    assert first.energy_j + second.energy_j == pytest.approx(whole["energy_j"], rel=1e-12)
    assert first.distance_m + second.distance_m == pytest.approx(whole["distance_m"],
                                                                  rel=1e-12)
    # a phase's COT is eq. 25 over its own steps, as the walk report computes it
    assert second.cot == pytest.approx(trajectory_cot(model, walk, 2)["cot"], rel=1e-12)
    assert first.steps + second.steps == len(walk.steps)
    assert max(second.peak_torque_nm) == pytest.approx(
        np.abs(walk.tau[walk.t >= times[2]]).max(), rel=1e-12)
