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
    pre_impact_state,
)

from uvg_ros.metrics.cot_stream import CotStream
from uvg_ros.model import relabel
from uvg_ros.model.names import HIP_X, KNEES, TORSO, angle_index, leg_joints
from uvg_ros.sim import simulator as simulator_mod
from uvg_ros.sim.events import signals_at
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
    # the first impact's loss from the pre-impact state integrated here to the event
    q_minus, dq_minus, q_event, dq_plus = pre_impact_state(sim, q0, dq0)
    lost = (kinetic_energy(model.params, q_minus, dq_minus)
            - kinetic_energy(model.params, q_event, dq_plus))
    # q- and dq- integrated to 1e-13 against the simulator's 1e-11: 1e-8 relative
    assert traj.steps[0].energy_loss == pytest.approx(lost, rel=1e-8)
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
    # one call at the start of each period up to the one the heelstrike falls in
    assert ctrl.calls == math.ceil(held.steps[0].time / ctrl.period)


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
# One run per guard: each starts where that guard, and only that one, is the first to
# fire; the run ends with its kind and its exact detail, the crossed guard at zero and
# every other guard still on its allowed side (a run that stopped for another reason,
# or a guard switched off, fails here).

#: The value of the crossed guard at the located event: the root finder's tolerance on
#: signals of order 1 m, 1 rad or 100 N.
AT_ZERO = 1e-8


def _guard_run(model, slope, z, steps=3, config=None):
    """Run from minimal state z on leg 1; return (trajectory, guard values at the end)."""
    sim = Simulator(model, slope, None, config)
    q, dq = model.state_from_reduced(np.asarray(z, float), 1)
    traj = sim.run(q, dq, 1, steps=steps)
    s = signals_at(model, sim.stance, sim.z, slope=slope)
    return traj, {g.name: float(g.value(s)) for g in sim.guards}


def _only(values, name):
    """``name`` is at its crossing and every other failure guard is clear of its own."""
    assert abs(values.pop(name)) < AT_ZERO
    assert all(v > 0 for v in values.values()), values


def test_hip_below_the_fall_height_is_a_fall():
    # compass gait on level ground, stance leg 0.9 rad behind the vertical and falling
    # back slowly, the swing leg further back (its foot well above the ground): the hip
    # sinks to fall_height x L = 0.5 m with the stance foot still pressed down
    model = compass_model()
    traj, values = _guard_run(model, 0.0, [0.9, 0, 1.3, 0, 0.3, 0, 0, 0])
    _assert_stopped(traj, "fall", 0)
    fall_y = SimConfig().fall_height * model.params.leg_length
    assert traj.failure.detail == f"hip height {fall_y:.3f} m below {fall_y:.3f} m"
    _only(values, "hip_low")


@pytest.mark.parametrize("edge", ["off_heel", "off_toe"])
def test_stance_foot_rolling_off_its_sole_is_a_fall(edge):
    """Kneed fixture, stance tibia tilted so the contact is 0.05 rad of normal angle from
    one end of the sole, turning towards it (forward: heel; back: toe)."""
    model = kneed_model()
    lo, hi = model.foot.beta_range
    beta, rate = (lo + 0.05, 2.0) if edge == "off_heel" else (hi - 0.05, -2.0)
    z = np.zeros(2 * model.n_angles)
    z[angle_index(leg_joints(1)[0])] = -math.pi / 2 - beta  # straight stance knee
    z[angle_index(leg_joints(2)[1])] = 0.3
    z[angle_index(TORSO)] = math.pi / 2
    z[model.n_angles + angle_index(leg_joints(1)[0])] = rate
    traj, values = _guard_run(model, 0.0, z)
    _assert_stopped(traj, "fall", 0)
    part = "heel" if edge == "off_heel" else "toe"
    assert traj.failure.detail == f"stance foot rolled off its {part}"
    assert traj.failure.time < 0.05  # 0.05 rad at 2 rad/s, no more
    _only(values, edge)


def test_swing_knee_past_its_range_is_a_knee_failure():
    # kneed fixture upright, swing knee at 95 deg flexing at 5 rad/s (range tops at 100)
    model = kneed_model()
    z = np.zeros(2 * model.n_angles)
    swing_knee = angle_index(leg_joints(2)[1])
    z[swing_knee] = math.radians(95.0)
    z[angle_index(TORSO)] = math.pi / 2
    z[model.n_angles + swing_knee] = 5.0
    traj, values = _guard_run(model, 0.0, z)
    _assert_stopped(traj, "knee_buckle", 0)
    top = model.params.knee.range_deg[1]
    assert traj.failure.detail == f"swing knee flexed past the knee's range ({top:.0f} deg)"
    assert traj.q[-1][leg_joints(2)[1]] < math.radians(top) + 1e-3
    _only(values, "swing_knee_range")


def test_no_heelstrike_within_max_step_time_is_a_fall():
    # the compass gait's own step takes longer than the 0.2 s allowed here
    config = SimConfig(max_step_time=0.2)
    traj, values = _guard_run(compass_model(), COMPASS_SLOPE, COMPASS_GUESS, config=config)
    _assert_stopped(traj, "fall", 0)
    assert traj.failure.detail == "no heelstrike within 0.2 s of the step's start (step 1)"
    assert traj.failure.time == pytest.approx(0.2, abs=1e-12)
    assert all(v > 0 for v in values.values()), values  # no guard crossed


@pytest.mark.parametrize("integrator", ["compiled", "scipy"])
def test_an_integration_that_makes_no_progress_is_a_failure(monkeypatch, integrator):
    """With the max-step-time check off, a step that outlasts it has nowhere to go: every
    phase ends where it started. That is a failure after a few phases, not a run that
    asks again for ever (a hang, the recording growing)."""
    monkeypatch.setattr(Simulator, "_check_step_time", lambda self, t_limit: None)
    model = compass_model()
    q, dq = model.state_from_reduced(np.asarray(COMPASS_GUESS, float), 1)
    config = SimConfig(max_step_time=0.2, integrator=integrator)
    traj = Simulator(model, COMPASS_SLOPE, config=config).run(q, dq, 1, steps=1)
    assert traj.failure is not None and traj.failure.kind == "nonfinite", traj.failure
    assert traj.failure.detail == (f"integrator failed: no progress at t=0.2000 s in "
                                   f"{simulator_mod.STALLED_CALLS} phases in a row")
    assert traj.failure.time == pytest.approx(0.2, abs=1e-12)
    assert traj.steps_completed == 0 and traj.t[-1] <= 0.2 + 1e-12


def test_falling_backwards_lifts_the_stance_foot():
    # compass gait, stance leg well ahead and rotating backwards: the stance foot would
    # have to pull before the hip is low
    traj, values = _guard_run(compass_model(), COMPASS_SLOPE, [0.3, 0, -0.3, 0, 0.8, 0, 0, 0])
    _assert_stopped(traj, "fall", 0)
    assert traj.failure.detail == LIFTS
    _only(values, "foot_lifts")


LIFTS = "stance foot's normal force turned negative (the foot lifts)"


def test_toppling_forward_is_a_fall():
    # rates that pitch the walker forward until the stance foot would have to pull
    traj, values = _guard_run(compass_model(), COMPASS_SLOPE,
                              [0.1, 0, -0.1, 0, -3.5, 0, -3.5, 0])
    _assert_stopped(traj, "fall", 0)
    assert traj.failure.detail == LIFTS
    _only(values, "foot_lifts")


def test_loaded_flexed_stance_knee_buckles():
    # stance knee 10 deg flexed under the body's weight, nothing holding it
    traj, values = _guard_run(kneed_model(), -0.01,
                              [0.0, math.radians(10.0), -0.3, 0.3, math.pi / 2, 0, 0, 0, 0, 0])
    _assert_stopped(traj, "knee_buckle", 0)
    limit = SimConfig().buckle_deg
    assert traj.failure.detail == f"stance knee flexed to {limit:.1f} deg (limit {limit:g} deg)"
    stance_knee = leg_joints(1)[1]
    # stopped at the buckle limit
    assert traj.q[-1][stance_knee] < math.radians(limit) + 1e-3
    _only(values, "stance_knee_buckle")


def test_swing_foot_into_the_ground_behind_is_a_scuff():
    # swing leg behind, knee almost straight, swinging forward: the foot meets the
    # ground behind the stance foot
    model = kneed_model()
    traj, values = _guard_run(model, -0.01,
                              [0.0, 0.0, -0.2, 0.05, math.pi / 2, -0.3, 0, 1.0, 0.0, 0])
    _assert_stopped(traj, "scuff", 0)
    q = traj.final.q
    behind = contact_point(model, q, 1)[0] - contact_point(model, q, 2)[0]
    assert behind > 0
    # the swing foot's lowest point is its contour point under the tibia, on the ground
    assert abs(contact_point(model, q, 2)[1]) < AT_ZERO
    assert traj.failure.detail == (f"swing foot hit the ground {behind * 1000:.1f} mm "
                                   "behind the stance foot")
    assert all(v > 0 for v in values.values()), values  # a touchdown, no failure guard


def test_trailing_foot_that_does_not_lift_is_no_liftoff():
    """Compass gait, stance leg turning fast forward and the swing leg as fast backwards:
    at the heelstrike the new stance leg's reaction drives the trailing foot into the
    ground. The detail gives the trailing foot's normal speed after the impact, here from
    the independent kinematics (physics_support) at the recorded post-impact state."""
    model = compass_model()
    z = np.array(COMPASS_GUESS)
    z[4], z[6] = -1.5, 2.0  # stance and swing rates (rad/s)
    traj, _ = _guard_run(model, COMPASS_SLOPE, z)
    _assert_stopped(traj, "no_liftoff", 1)
    assert traj.failure.time == traj.steps[0].time  # at the impact itself
    i = np.flatnonzero(traj.t == traj.steps[0].time)[-1]
    q, dq_plus = traj.q[i], traj.dq[i]
    h = 1e-20  # complex step: exact to rounding
    lift = float(np.imag(contact_point(model, q + 1j * h * dq_plus, 1)[1]) / h)
    assert lift < 0
    assert traj.failure.detail == (f"trailing foot leaves the impact with normal speed "
                                   f"{lift:.3g} m/s (it would stay on the ground)")


def test_kneed_heelstrike_that_needs_a_pulling_stance_foot_is_a_fall():
    # the kneed fixture's heelstrike is not a clean transfer of support: right after the
    # impact the new stance foot would need a pulling force (caught at the phase's start)
    traj, values = _guard_run(kneed_model(), -0.01,
                              [0.05, 0.0, -0.1, 0.6, math.pi / 2, -1.0, 0.0, 3.0, -1.0, 0.0],
                              steps=5)
    _assert_stopped(traj, "fall", 1)
    assert traj.failure.detail == LIFTS
    assert traj.failure.time == traj.steps[0].time
    assert values.pop("foot_lifts") < 0 and all(v > 0 for v in values.values()), values


def test_non_finite_initial_state():
    model = compass_model()
    q, dq = model.state_from_reduced(COMPASS_GUESS, 1)
    dq[leg_joints(1)[0]] = math.nan
    traj = Simulator(model, COMPASS_SLOPE).run(q, dq, 1, steps=3)
    _assert_stopped(traj, "nonfinite", 0)
    assert traj.failure.detail == "initial state is not finite"
    assert len(traj.t) == 0


def test_non_finite_controller_output():
    class Broken:
        period = 0.02

        def torques(self, state):
            return np.array([0.0, math.inf, 0.0, 0.0])

    traj = _run(compass_model(), COMPASS_SLOPE, COMPASS_GUESS, controller=Broken())
    _assert_stopped(traj, "nonfinite", 0)
    assert traj.failure.detail == (f"controller returned {np.array([0.0, math.inf, 0.0, 0.0])!r}"
                                   " (need 4 finite torques)")
    assert traj.failure.time == 0.0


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
    assert traj.failure.detail == "stance knee flexed to 20.0 deg (limit 15 deg)"
    assert traj.failure.time == 0.0


def test_stance_foot_pulled_at_the_start_is_a_fall_at_once():
    # so fast that the stance foot would need a pulling normal force from t = 0
    model = compass_model()
    z = np.array([0.1, 0, -0.1, 0, -4.0, 0, 0, 0])
    assert np.asarray(model.grf[1](z, np.zeros(6), COMPASS_SLOPE)).ravel()[1] < 0
    traj = _run(model, COMPASS_SLOPE, z)
    _assert_stopped(traj, "fall", 0)
    assert traj.failure.detail == LIFTS
    assert traj.failure.time == 0.0  # caught by the check at the phase's start


# ------------------------------------------------------------------ leg relabelling
@pytest.mark.parametrize("make", [compass_model, kneed_model], ids=["compass", "kneed"])
def test_relabelling_is_the_mirror_symmetry_of_the_dynamics(make):
    """Stance on leg 2 is stance on leg 1 with the legs' names exchanged: the leg-2
    dynamics at the relabelled state and forces are the relabelled leg-1 dynamics (the
    torso, if any, and the hip stay in place)."""
    model, rng = make(), np.random.default_rng(11)
    n, k = model.n, model.n_angles
    by_hand = [0, 1, 4, 5, 2, 3, 6][:n]  # x_h, y_h, leg 2's (femur, knee), leg 1's, torso
    assert (relabel.full(n) @ np.arange(n)).tolist() == by_hand
    z_hand = [2, 3, 0, 1, 4][:k]
    assert (relabel.minimal(k) @ np.arange(2 * k)).tolist() == z_hand + [k + i for i in z_hand]
    assert relabel.motors(np.arange(4)).tolist() == [2, 3, 0, 1]
    assert relabel.motors(np.arange(8).reshape(2, 4)).tolist() == [[2, 3, 0, 1], [6, 7, 4, 5]]
    W, Wz = relabel.full(n), relabel.minimal(k)
    for _ in range(3):
        z = np.concatenate([rng.uniform(-0.3, 0.3, k), rng.uniform(-1.0, 1.0, k)])
        if model.has_torso:
            z[angle_index(TORSO)] = math.pi / 2
        tau = rng.normal(0.0, 3.0, 4)
        u = model.actuation @ tau
        assert np.allclose(model.actuation @ relabel.motors(tau), W @ u, rtol=0, atol=1e-15)
        leg1 = np.asarray(model.rhs[1](z, u, COMPASS_SLOPE)).ravel()
        leg2 = np.asarray(model.rhs[2](Wz @ z, W @ u, COMPASS_SLOPE)).ravel()
        # the same expressions with the legs' symbols exchanged: rounding only
        np.testing.assert_allclose(leg2, Wz @ leg1, rtol=1e-10, atol=1e-10)


def test_impact_locks_the_kneecaps_by_default():
    """Both knees straight on their caps (kneed fixture) and extending into them at the
    heelstrike: by default the caps are rigid stops in the impact, which keeps both knees
    from flexing backwards; without the lock the impact turns them past the cap."""
    model = kneed_model()
    z = np.array([0.25, 0.0, -0.25, 0.0, math.pi / 2, 0.548, -0.921, -1.836, -1.934, 1.253])
    q, dq = model.state_from_reduced(z, 1)
    default, _ = model.heelstrike(q, dq, 2)
    locked, _ = model.heelstrike(q, dq, 2, lock_kneecaps=True)
    free, _ = model.heelstrike(q, dq, 2, lock_kneecaps=False)
    assert default.tolist() == locked.tolist()
    knees = list(KNEES)
    assert np.abs(locked[knees]).max() < 1e-12  # held on the caps
    assert np.abs(free[knees]).max() > 1.0       # rad/s: the unlocked impact moves them
