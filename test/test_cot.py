"""Eq. 25 (COT with the absolute value of motor power) against a case worked out by
hand (``physics_support.opposite_power_case``), in which motors work against their
joint's motion for part of the step: absolute and net power give COTs 2.75 times apart,
so a COT from net power fails here. The same case through the library functions, the
online accumulator, a simulated trajectory's record and the monitor's stream."""

from __future__ import annotations

import math

import numpy as np
import pytest
from physics_support import compass_model, kneed_model, opposite_power_case

from uvg_ros.metrics.cot import CotAccumulator, energy, motor_power, trajectory_cot
from uvg_ros.metrics.cot_stream import CotStream
from uvg_ros.sim.simulator import StepEvent, Trajectory

#: Sums of a few products of short decimals: rounding only.
EXACT = 1e-12
MODELS = {"no-torso": compass_model, "torso": kneed_model}


@pytest.fixture(params=sorted(MODELS))
def model(request):
    return MODELS[request.param]()


def _stamp(t: float) -> int:
    return int(round(t * 1e9))


def test_the_hand_case_tells_absolute_from_net_power(model):
    case = opposite_power_case(model)
    assert case.energy_j / case.net_energy_j == pytest.approx(2.75, rel=EXACT)
    omega = np.array([model.joint_rates(dq) for dq in case.dq])
    power = motor_power(case.tau, omega)
    # somewhere a torque opposes its joint's motion
    assert np.any(case.tau * omega < 0)
    assert np.all(power >= 0)
    np.testing.assert_allclose(energy(case.t, power), [0.8, 0.6, 0.8, 0.0], atol=EXACT)


def test_energy_of_fewer_than_two_samples_is_zero():
    assert energy(np.array([0.3]), np.ones((1, 4))).tolist() == [0.0] * 4
    assert energy(np.zeros(0), np.zeros((0, 4))).tolist() == [0.0] * 4
    # two samples: one trapezoid, (1 + 3) / 2 W x 0.5 s
    assert energy([0.0, 0.5], [[1, 0, 0, 0], [3, 0, 0, 0]]).tolist() == [1.0, 0, 0, 0]


def test_accumulator_is_eq25(model):
    case = opposite_power_case(model)
    p = model.params
    acc = CotAccumulator(p.total_mass, p.gravity)
    for t, dq, tau, x in zip(case.t, case.dq, case.tau, case.hip_x, strict=True):
        acc.add_sample(float(t), tau, model.joint_rates(dq), float(x))
    step_cot, step_energy, distance = acc.heelstrike(float(case.hip_x[-1]))
    assert step_energy == pytest.approx(case.energy_j, rel=EXACT)
    assert distance == pytest.approx(case.distance_m, rel=EXACT)
    assert step_cot == pytest.approx(case.cot, rel=EXACT)
    assert acc.cumulative_cot == pytest.approx(case.cot, rel=EXACT)
    assert (acc.steps, acc.total_energy) == (1, step_energy)


def test_accumulator_counts_steps_and_refuses_no_progress():
    acc = CotAccumulator(10.0, 10.0)
    acc.add_sample(0.0, [1, 0, 0, 0], [2, 0, 0, 0], 1.0)  # 2 W
    acc.add_sample(0.5, [1, 0, 0, 0], [2, 0, 0, 0], 1.2)
    assert acc.heelstrike(1.5) == pytest.approx((1.0 / (100 * 0.5), 1.0, 0.5), rel=EXACT)
    acc.add_sample(1.0, [1, 0, 0, 0], [-2, 0, 0, 0], 1.5)  # |-2 W|: 0.5 s x 2 W = 1 J
    cot, step_energy, distance = acc.heelstrike(1.5)     # a step that went nowhere
    assert np.isnan(cot) and (step_energy, distance) == pytest.approx((1.0, 0.0), rel=EXACT)
    # cumulative over both steps: 2 J over 0.5 m
    assert acc.cumulative_cot == pytest.approx(2.0 / (100 * 0.5), rel=EXACT)
    assert acc.steps == 2


def test_heelstrike_before_any_sample_starts_there():
    acc = CotAccumulator(10.0, 10.0)
    assert acc.heelstrike(2.0)[1:] == (0.0, 0.0)
    acc.add_sample(0.0, [1, 0, 0, 0], [1, 0, 0, 0], 2.0)
    acc.add_sample(1.0, [1, 0, 0, 0], [1, 0, 0, 0], 2.5)
    assert acc.heelstrike(2.5)[2] == pytest.approx(0.5, rel=EXACT)


def _trajectory(model, case, before=0.0):
    """The case as a simulator record whose single heelstrike closes it; ``before`` s of
    extra samples at the start (a first step) with 1 W on every motor over 0.1 m."""
    q = np.zeros((len(case.t), model.n))
    q[:, 0] = case.hip_x
    t, dq, tau = case.t, case.dq, case.tau
    steps = [StepEvent(1, float(t[-1]), float(q[-1, 0]), 0.4, 0.8, 0.0, 2)]
    if before:
        lead_t = np.array([0.0, before])
        lead_q = np.zeros((2, model.n))
        lead_q[:, 0] = [-0.1, 0.0]
        lead_dq = np.zeros((2, model.n))
        lead_tau = np.zeros((2, 4))  # no power: the first step costs nothing
        t, q = np.r_[lead_t, t + before], np.vstack([lead_q, q])
        dq, tau = np.vstack([lead_dq, dq]), np.vstack([lead_tau, tau])
        steps = [StepEvent(1, before, 0.0, 0.1, before, 0.0, 2),
                 StepEvent(2, float(t[-1]), float(q[-1, 0]), 0.4, 0.8, 0.0, 1)]
    return Trajectory(t=t, q=q, dq=dq, tau=tau, lam=np.zeros((len(t), 2)),
                      stance=np.ones(len(t), int), steps=steps)


def test_trajectory_cot_is_eq25(model):
    case = opposite_power_case(model)
    out = trajectory_cot(model, _trajectory(model, case))
    assert out["cot"] == pytest.approx(case.cot, rel=EXACT)
    assert out["energy_j"] == pytest.approx(case.energy_j, rel=EXACT)
    assert out["distance_m"] == pytest.approx(case.distance_m, rel=EXACT)
    assert out["duration_s"] == pytest.approx(0.8, rel=EXACT)
    np.testing.assert_allclose(out["per_motor_energy_j"], [0.8, 0.6, 0.8, 0.0], atol=EXACT)


def test_trajectory_cot_over_a_later_step_only(model):
    """Steps 1..2 of a record whose step 0 moved the hip 0.1 m at no cost: only the
    case's step counts, from the first heelstrike's hip position."""
    case = opposite_power_case(model)
    traj = _trajectory(model, case, before=0.5)
    later = trajectory_cot(model, traj, first_step=1)
    assert later["energy_j"] == pytest.approx(case.energy_j, rel=EXACT)
    assert later["distance_m"] == pytest.approx(case.distance_m, rel=EXACT)
    assert later["duration_s"] == pytest.approx(0.8, rel=EXACT)
    first = trajectory_cot(model, traj, 0, 1)
    assert (first["energy_j"], first["distance_m"]) == pytest.approx((0.0, 0.1), abs=EXACT)
    whole = trajectory_cot(model, traj)
    assert whole["distance_m"] == pytest.approx(0.5, rel=EXACT)
    assert whole["cot"] == pytest.approx(case.cot * 0.4 / 0.5, rel=EXACT)
    # a run that ends before its first heelstrike: the distance is the hip's last x
    open_run = trajectory_cot(model, traj, 0, 0)
    assert open_run["distance_m"] == pytest.approx(-0.1 - traj.q[0, 0], abs=EXACT)
    assert np.isnan(open_run["cot"])


@pytest.mark.parametrize("hip_rate", [0.0, -0.5], ids=["in-place", "backwards"])
def test_trajectory_cot_of_no_progress_is_nan(model, hip_rate):
    """The case's energy spent while the hip stays put or moves back: no COT."""
    case = opposite_power_case(model)
    traj = _trajectory(model, case)
    traj.q[:, 0] = hip_rate * case.t
    out = trajectory_cot(model, traj)
    assert np.isnan(out["cot"])
    assert out["energy_j"] == pytest.approx(case.energy_j, rel=EXACT)
    assert out["distance_m"] == pytest.approx(hip_rate * 0.8, abs=EXACT)


def test_cot_stream_is_eq25(model):
    case = opposite_power_case(model)
    stream = CotStream(model)
    # efforts first for the odd samples, states first for the even ones
    for i, (t, dq, tau, x) in enumerate(zip(case.t, case.dq, case.tau, case.hip_x,
                                            strict=True)):
        if i % 2:
            assert stream.add_effort(_stamp(t), tau) == []
            assert stream.add_state(_stamp(t), dq, x, 1) == []
        else:
            assert stream.add_state(_stamp(t), dq, x, 1) == []
            assert stream.add_effort(_stamp(t), tau) == []
    end = _stamp(case.t[-1])
    assert stream.add_heelstrike(end, 0, float(case.hip_x[-1]), 0.8) == []  # end unknown
    (report,) = stream.end(end)
    assert report["step_index"] == 0 and report["stamp"] == end
    assert report["step_energy"] == pytest.approx(case.energy_j, rel=EXACT)
    assert report["step_distance"] == pytest.approx(case.distance_m, rel=EXACT)
    assert report["step_cot"] == pytest.approx(case.cot, rel=EXACT)
    assert report["cumulative_cot"] == pytest.approx(case.cot, rel=EXACT)
    assert report["cumulative_energy"] == pytest.approx(case.energy_j, rel=EXACT)
    assert report["cumulative_distance"] == pytest.approx(case.distance_m, rel=EXACT)
    assert report["speed"] == pytest.approx(0.5, rel=EXACT)
    assert stream.cumulative_cot == pytest.approx(case.cot, rel=EXACT)
    assert (stream.samples, stream.lost) == (9, 0)


# ---------------------------------------------------------------- the stream's order
def _feed(stream, stamp, stance=1, hip_x=None, tau=(1.0, 0, 0, 0)):
    """A state with hip rate 0 and leg1-hip rate 1 rad/s under ``tau`` (1 W by
    default), hip at stamp/1e9 m unless given."""
    dq = np.zeros(stream.model.n)
    dq[2] = 1.0
    x = stamp * 1e-9 if hip_x is None else hip_x
    return stream.add_state(stamp, dq, x, stance) + stream.add_effort(stamp, tau)


S = 100_000_000  # ns: 0.1 s between control instants


def test_cot_stream_ignores_resent_and_duplicate_states():
    stream = CotStream(compass_model())
    assert _feed(stream, S) == []
    assert _feed(stream, S) == []          # the same state again, after it was fed
    dq = np.zeros(6)
    assert stream.add_state(2 * S, dq, 0.2, 1) == []
    assert stream.add_state(2 * S, dq, 0.2, 1) == []  # twice while it waits for torques
    assert stream.add_effort(2 * S, (1.0, 0, 0, 0)) == []
    assert _feed(stream, 3 * S) == []
    assert (stream.samples, stream.lost) == (3, 0)


def test_cot_stream_waits_at_a_stance_change_for_its_heelstrike():
    """A state on the other leg means a heelstrike lies before it: that sample waits for
    the heelstrike, which closes the step at once; the heelstrikes may come out of order
    and one may carry the same stamp as the first state after it."""
    stream = CotStream(compass_model())
    assert _feed(stream, 0) + _feed(stream, S) == []
    assert _feed(stream, 2 * S, stance=2) == []       # its heelstrike is still on the way
    assert stream.samples == 2
    assert stream.add_heelstrike(4 * S + 1, 1, 0.4, 0.2) == []  # the next step's, early
    assert stream.samples == 2                        # still waiting for the first one
    (first,) = stream.add_heelstrike(2 * S, 0, 0.2, 0.2)   # at the changed state's stamp
    assert stream.samples == 3                        # fed right after the step closed
    # 1 W over 0.1 s from 0 to 0.1 m: step 0 is the samples at 0 and 0.1 s
    assert (first["step_index"], first["step_energy"]) == (0, pytest.approx(0.1, rel=EXACT))
    assert first["step_distance"] == pytest.approx(0.2, rel=EXACT)
    assert _feed(stream, 3 * S, stance=2) + _feed(stream, 4 * S, stance=2) == []
    (second,) = _feed(stream, 5 * S, stance=1)
    assert second["step_index"] == 1
    # 0.1 -> 0.4 s: three trapezoids of 1 W
    assert second["step_energy"] == pytest.approx(0.3, rel=EXACT)


def test_cot_stream_skips_every_lost_state_at_once():
    stream = CotStream(compass_model())
    assert _feed(stream, 0) == []
    dq = np.zeros(6)
    assert stream.add_state(S, dq, 0.1, 1) + stream.add_state(2 * S, dq, 0.2, 1) == []
    assert _feed(stream, 3 * S) == []  # torques of 1 and 2 never come
    assert (stream.samples, stream.lost) == (2, 2)


def test_cot_stream_ends_at_the_earliest_announced_end():
    stream = CotStream(compass_model())
    assert _feed(stream, 0) + _feed(stream, S) + _feed(stream, 2 * S) == []
    assert stream.add_heelstrike(2 * S, 0, 0.2, 0.0) == []
    assert stream.add_heelstrike(3 * S, 1, 0.3, 0.1) == []
    (report,) = stream.end(2 * S)
    assert report["step_index"] == 0 and math.isnan(report["speed"])  # a zero period
    assert _feed(stream, 3 * S) + _feed(stream, 4 * S) == []
    assert stream.end(4 * S) == []  # a later end announced second does not move it
    assert [r["step_index"] for r in stream.flush()] == [1]


# ------------------------------------------------------------------ the stream's cost
def _counted(op):
    def compare(self, other):
        _CountedStamp.comparisons += 1
        return op(int(self), int(other))
    return compare


class _CountedStamp(int):
    """A stamp that counts how often the stream compares it (or with it)."""

    comparisons = 0
    __lt__, __le__ = _counted(int.__lt__), _counted(int.__le__)
    __gt__, __ge__ = _counted(int.__gt__), _counted(int.__ge__)
    __eq__, __ne__ = _counted(int.__eq__), _counted(int.__ne__)
    __hash__ = int.__hash__


def _comparisons_to_analyse(model, states: int) -> int:
    """Stamp comparisons the stream makes over a recording of ``states`` control instants
    (1 kHz, a heelstrike every 100) in the order ``uvg-ros analyze`` feeds it: each
    state with its torques, then every heelstrike, so every state after the first
    stance change waits for the heelstrikes."""
    stream, n = CotStream(model), model.n
    _CountedStamp.comparisons = 0
    for k in range(states):
        stamp = _CountedStamp(1_000_000 * k)
        stream.add_state(stamp, np.full(n, 0.1), 0.001 * k, 1 + (k // 100) % 2)
        stream.add_effort(stamp, np.full(4, 0.5))
    for step in range(states // 100):
        strike = _CountedStamp(1_000_000 * 100 * (step + 1) - 500_000)
        stream.add_heelstrike(strike, step, 0.1 * (step + 1), 0.1)
    stream.flush()
    assert len(stream.reports) == states // 100 and stream.samples == states
    assert not stream._waiting  # (nothing is kept of the states fed: memory)
    return _CountedStamp.comparisons


def test_the_stream_grows_linearly_with_the_recording():
    """Four times the recording, about four times the work (a heap's log factor allows
    a little more): a stream that looked at every waiting state per input was sixteen
    times (O(n^2)); counted in comparisons of stamps, not timed."""
    model = compass_model()
    short, long = (_comparisons_to_analyse(model, states) for states in (1000, 4000))
    assert long / short < 6.0, (short, long)


# ------------------------------------------------------- many states at once (analyze's)
def _stream_state(stream: CotStream) -> tuple:
    """Everything a stream holds: its reports, counts, sums and what waits in it."""
    acc = stream.acc
    return (stream.reports, stream.samples, stream.lost, acc.total_energy,
            acc.total_distance, acc.steps, acc._step_energy, acc._last, acc._step_x0,
            stream._last_stamp, stream._last_stance, stream._latest_effort,
            sorted(stream._states), sorted(stream._efforts), stream._strikes)


def _synthetic_run(model, rng) -> tuple:
    """A made-up recording with what a recording can hold: re-sent states (a stamp
    twice in a row), states whose torques were lost (in runs of any length, also at the
    start and at the end), a stance change whose heelstrike never came or comes late,
    rates and torques of very different sizes (so that the order of any sum shows)."""
    n = int(rng.integers(50, 400))
    stamps = np.cumsum(rng.integers(1, 4, n)) * 1_000_000
    stamps = np.sort(np.concatenate([stamps, stamps[rng.random(n) < 0.05]]))
    count = len(stamps)
    dq = rng.standard_normal((count, model.n)) * 10.0 ** rng.integers(-4, 3, (count, 1))
    hip_x = np.cumsum(rng.random(count)) * 1e-3
    changes = np.sort(rng.choice(np.arange(3, count), int(rng.integers(1, 8)),
                                 replace=False))
    stance = 1 + np.searchsorted(changes, np.arange(count), side="right") % 2
    tau = rng.standard_normal((count, 4)) * 10.0 ** rng.integers(-3, 3, (count, 1))
    has_tau = rng.random(count) > rng.choice([0.0, 0.1, 0.5])
    strikes = [(int(stamps[c]) + int(rng.choice([-500_000, 0, 0, 0, 500_000])), i,
                float(hip_x[c]), 0.6) for i, c in enumerate(changes) if rng.random() < 0.9]
    return stamps, dq, hip_x, stance, tau, has_tau, strikes


def test_many_states_at_once_give_the_one_by_one_figures_to_the_bit(model):
    """``add_states`` (what ``uvg-ros analyze`` feeds a recording with) against
    ``add_state`` and ``add_effort`` one state after the other (the monitor node's
    path), on made-up recordings of every irregularity: the same reports, counts and
    sums, exactly (==, not close), and the same inputs left waiting, whatever the
    pieces the states come in."""
    rng = np.random.default_rng(7)
    for _ in range(60):
        stamps, dq, hip_x, stance, tau, has_tau, strikes = _synthetic_run(model, rng)
        one, many = CotStream(model), CotStream(model)
        for stream in (one, many):
            for strike in strikes:
                stream.add_heelstrike(*strike)
        one_out, many_out = [], []
        for k, stamp in enumerate(stamps.tolist()):
            one_out += one.add_state(stamp, dq[k], float(hip_x[k]), int(stance[k]))
            if has_tau[k]:
                one_out += one.add_effort(stamp, tau[k])
        cuts = np.sort(rng.choice(len(stamps), int(rng.integers(0, 4)), replace=False))
        for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, len(stamps)], strict=True):
            many_out += many.add_states(stamps[lo:hi], dq[lo:hi], hip_x[lo:hi],
                                        stance[lo:hi], tau[lo:hi], has_tau[lo:hi])
        assert many_out == one_out
        assert _stream_state(many) == _stream_state(one)
        assert many.flush() == one.flush()
        assert _stream_state(many) == _stream_state(one)


def test_many_states_at_once_sum_each_step_in_time_order():
    """The steps' energies are the trapezoids added one after another, as one state at
    a time adds them: a pairwise sum (np.sum's) of the same trapezoids differs in the
    last bits, and is not what the monitor reports."""
    model = compass_model()
    count = 2000
    stamps = np.arange(count, dtype=np.int64) * 1_000_000
    # two samples of 4 W, then 2000 of 4e-12 W: each small trapezoid is below half a
    # unit in the last place of the first ones, so added in order they are lost, and
    # added among themselves first (pairwise) they are not
    dq = np.full((count, model.n), 1e-12)
    dq[:2] = 1.0
    tau = np.ones((count, 4))
    stream = CotStream(model)
    stream.add_heelstrike(int(stamps[-1]) + 1, 0, 1.0, 2.0)
    stream.add_states(stamps, dq, np.zeros(count), np.ones(count), tau, np.ones(count, bool))
    (report,) = stream.flush()
    power = np.array([float(np.sum(np.abs(tau[k] * model.joint_rates(dq[k]))))
                      for k in range(count)])
    pieces = 0.5 * (power[1:] + power[:-1]) * np.diff(stamps * 1e-9)
    in_order = 0.0
    for piece in pieces:
        in_order += piece
    assert report["step_energy"] == in_order
    assert report["step_energy"] != float(np.sum(pieces))  # the case tells them apart
