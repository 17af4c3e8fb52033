"""Hybrid simulator: step records, and each failure mode detected, reported with its
step and time, and never run past."""

from __future__ import annotations

import math

import numpy as np
import pytest
from physics_support import (
    COMPASS_GUESS,
    COMPASS_SLOPE,
    compass_model,
    contact_point,
    kinetic_energy,
    kneed_model,
)

from uvg_ros.metrics.cot_stream import CotStream
from uvg_ros.model.names import HIP_X, leg_joints
from uvg_ros.sim.session import SimSession, reference_run
from uvg_ros.sim.simulator import FAILURES, SimConfig, Simulator


def _run(model, slope, z, steps=3, controller=None):
    q, dq = model.state_from_reduced(np.asarray(z, float), 1)
    return Simulator(model, slope, controller).run(q, dq, 1, steps=steps)


def _assert_stopped(traj, kind, step):
    """The failure is the expected one, and nothing was simulated after it."""
    assert traj.failure is not None, "no failure reported"
    assert traj.failure.kind == kind, traj.failure
    assert traj.failure.kind in FAILURES
    assert traj.failure.step == step and traj.steps_completed == step
    assert traj.failure.detail
    if len(traj.t):
        assert traj.t.max() <= traj.failure.time + 1e-12
    if traj.steps:
        assert traj.steps[-1].time <= traj.failure.time


# ------------------------------------------------------------------------ step record
def test_step_events_match_an_independent_account():
    model = compass_model()
    q0, dq0 = model.state_from_reduced(COMPASS_GUESS, 1)
    sim = Simulator(model, COMPASS_SLOPE, config=SimConfig(rtol=1e-11, atol=1e-12))
    traj = sim.run(q0, dq0, 1, steps=3)
    assert traj.failure is None and traj.steps_completed == 3
    feet = [contact_point(model, q0, 1)[0]]
    t_prev = 0.0
    for event in traj.steps:
        i = np.flatnonzero((traj.t == event.time) & (traj.stance == event.new_stance))[-1]
        q, dq_plus = traj.q[i], traj.dq[i]
        feet.append(contact_point(model, q, event.new_stance)[0])
        assert event.step_length == pytest.approx(feet[-1] - feet[-2], abs=1e-12)
        assert event.step_period == pytest.approx(event.time - t_prev, abs=1e-12)
        assert event.hip_x == pytest.approx(q[HIP_X], abs=1e-12)
        # the impact loses what kinetic energy the independent sum says it keeps
        kept = kinetic_energy(model.params, q, dq_plus)
        before = traj.dq[i - 1]  # last sample before the impact, <= record_dt earlier
        assert 0 < event.energy_loss < kinetic_energy(model.params, traj.q[i - 1], before)
        assert kept > 0
        t_prev = event.time
    # near the gait, consecutive steps are alike (a wrong impact map would not be)
    lengths = [e.step_length for e in traj.steps]
    assert np.ptp(lengths) < 0.01 * np.mean(lengths)


def test_zero_order_hold_controller_is_called_once_per_period():
    class Zero:
        period = 0.05

        def __init__(self):
            self.calls = 0

        def torques(self, state):
            self.calls += 1
            return np.zeros(4)

    model, ctrl = compass_model(), Zero()
    held = _run(model, COMPASS_SLOPE, COMPASS_GUESS, steps=1, controller=ctrl)
    passive = _run(model, COMPASS_SLOPE, COMPASS_GUESS, steps=1)
    # zero torques: the same motion (both integrate to rtol 1e-9)
    assert held.steps[0].time == pytest.approx(passive.steps[0].time, abs=1e-7)
    expected = math.ceil(held.steps[0].time / ctrl.period)
    assert expected <= ctrl.calls <= expected + 1


class _Zero:
    """A held controller that applies no torque."""

    period = 0.02

    def torques(self, state):
        return np.zeros(4)


def test_reference_run_makes_the_calls_of_the_batch_run():
    """reference_run steps a session one control period at a time, as the lockstep graph
    does, and Simulator.run makes the same calls: the same steps, speed and end time, and
    the monitor sees every heelstrike."""
    model = compass_model()
    q0, dq0 = model.state_from_reduced(COMPASS_GUESS, 1)
    stream = CotStream(model)
    session = SimSession(model, COMPASS_SLOPE, _Zero.period, q0, dq0, 1, steps=2)
    ref = reference_run(session, _Zero(), stream)
    batch = Simulator(model, COMPASS_SLOPE, _Zero()).run(q0, dq0, 1, steps=2)
    assert (ref.status, ref.steps) == ("done", 2) and batch.failure is None
    speed = (batch.steps[-1].hip_x - q0[HIP_X]) / sum(s.step_period for s in batch.steps)
    # same calls with the same numbers: equal to rounding
    assert ref.speed == pytest.approx(speed, rel=1e-12)
    assert ref.time == pytest.approx(batch.final.t, abs=1e-12)
    assert [r["step_index"] for r in stream.reports] == [0, 1]


# ------------------------------------------------------------------------- failures
def test_falling_backwards_is_a_fall():
    # compass gait, stance leg well ahead and rotating backwards: it falls back
    traj = _run(compass_model(), COMPASS_SLOPE, [0.3, 0, -0.3, 0, 0.8, 0, 0, 0])
    _assert_stopped(traj, "fall", 0)


def test_toppling_forward_is_a_fall():
    # rates that pitch the walker forward until the stance foot would have to pull
    traj = _run(compass_model(), COMPASS_SLOPE, [0.1, 0, -0.1, 0, -3.5, 0, -3.5, 0])
    _assert_stopped(traj, "fall", 0)
    assert "normal force" in traj.failure.detail


def test_loaded_flexed_stance_knee_buckles():
    # stance knee 10 deg flexed under the body's weight, nothing holding it
    traj = _run(kneed_model(), -0.01,
                [0.0, math.radians(10.0), -0.3, 0.3, math.pi / 2, 0, 0, 0, 0, 0])
    _assert_stopped(traj, "knee_buckle", 0)
    stance_knee = leg_joints(1)[1]
    # stopped at the buckle limit
    assert traj.q[-1][stance_knee] < math.radians(SimConfig().buckle_deg) + 1e-3


def test_swing_foot_into_the_ground_behind_is_a_scuff():
    # swing leg behind, knee almost straight, swinging forward: the foot meets the
    # ground behind the stance foot
    traj = _run(kneed_model(), -0.01,
                [0.0, 0.0, -0.2, 0.05, math.pi / 2, -0.3, 0, 1.0, 0.0, 0])
    _assert_stopped(traj, "scuff", 0)
    assert "behind" in traj.failure.detail


def test_trailing_foot_that_does_not_lift_is_reported():
    # the kneed fixture's heelstrike is not a clean transfer of support: the trailing
    # foot moves into the ground, or the new stance foot would need a pulling force at
    # once (checked at the start of the phase, before the trailing foot touches down)
    traj = _run(kneed_model(), -0.01,
                [0.05, 0.0, -0.1, 0.6, math.pi / 2, -1.0, 0.0, 3.0, -1.0, 0.0], steps=5)
    assert traj.failure is not None and traj.failure.step == 1
    assert traj.failure.kind in ("no_liftoff", "fall"), traj.failure
    if traj.failure.kind == "fall":
        assert "normal force" in traj.failure.detail
    # at the impact itself, or as the trailing foot touches down again right after it
    assert 0 <= traj.failure.time - traj.steps[0].time < 0.05


def test_non_finite_initial_state():
    model = compass_model()
    q, dq = model.state_from_reduced(COMPASS_GUESS, 1)
    dq[leg_joints(1)[0]] = math.nan
    traj = Simulator(model, COMPASS_SLOPE).run(q, dq, 1, steps=3)
    _assert_stopped(traj, "nonfinite", 0)
    assert len(traj.t) == 0


def test_non_finite_controller_output():
    class Broken:
        period = 0.02

        def torques(self, state):
            return np.array([0.0, math.inf, 0.0, 0.0])

    traj = _run(compass_model(), COMPASS_SLOPE, COMPASS_GUESS, controller=Broken())
    _assert_stopped(traj, "nonfinite", 0)


def test_stepping_api_stays_stopped_after_a_failure():
    model = kneed_model()
    q, dq = model.state_from_reduced(
        np.array([0.0, math.radians(10.0), -0.3, 0.3, math.pi / 2, 0, 0, 0, 0, 0]), 1)
    sim = Simulator(model, -0.01)
    sim.reset(q, dq, 1)
    sim.advance(1.0)
    assert sim.failure is not None and sim.failure.kind == "knee_buckle"
    t_failed = sim.t
    assert sim.advance(1.0) == [] and sim.t == t_failed


# Guards fire on downward zero crossings, so a state that starts already past a
# threshold must be caught by the check at the start of each phase.
def test_stance_knee_starting_past_the_buckle_limit():
    traj = _run(kneed_model(), -0.01,
                [0.0, math.radians(20.0), -0.3, 0.3, math.pi / 2, 0, 0, 0, 0, 0])
    _assert_stopped(traj, "knee_buckle", 0)


def test_stance_foot_pulled_at_the_start_is_a_fall_at_once():
    # so fast that the stance foot would need a pulling normal force from t = 0
    model = compass_model()
    z = np.array([0.1, 0, -0.1, 0, -4.0, 0, 0, 0])
    assert np.asarray(model.grf[1](z, np.zeros(6), COMPASS_SLOPE)).ravel()[1] < 0
    traj = _run(model, COMPASS_SLOPE, z)
    _assert_stopped(traj, "fall", 0)
    assert traj.failure.time < 1e-3
