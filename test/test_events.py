"""Each hybrid guard alone, at states chosen from geometry: its value is positive where the
walker is allowed, zero at the crossing, negative past it, and a crossing is described
with the right failure kind (as Drake's compass-gait test evaluates its collision guard
at chosen states). Also: the event vector's named components against independent
kinematics, touchdown's outcomes, and the guards as CasADi expressions."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from physics_support import COMPASS_GUESS, bodies, compass_model, contact_point, kneed_model

from uvg_ros.model.names import (
    EVENTS,
    HIP_Y,
    TORSO,
    angle_index,
    leg_joints,
    other_leg,
)
from uvg_ros.sim.events import (
    FAILURES,
    FALL,
    HEELSTRIKE,
    KNEE_BUCKLE,
    MIN_STEP_FRACTION,
    NO_LIFTOFF,
    PASS,
    RETOUCH_TIME,
    SCUFF,
    Signals,
    signals_at,
    stance_guards,
    stance_signals,
    touchdown,
)
from uvg_ros.sim.simulator import SimConfig

CONFIG = SimConfig()
#: The compass gait's half inter-leg angle at heelstrike (rad; its passive gait at 3 deg).
ALPHA = float(COMPASS_GUESS[0])
#: Values at a constructed crossing are rounding only: the states put the signal on the
#: limit in closed form (1e-12 of quantities of order 1 m or 1 rad).
ZERO = 1e-12
STANCES = (1, 2)


def _guard(model, name):
    guards = {g.name: g for g in stance_guards(model, CONFIG.fall_height, CONFIG.buckle_deg)}
    return guards[name]


def _z(model, stance, stance_angles=(0.0, 0.0), swing_angles=(0.0, 0.0), rates=None):
    """Minimal state with the stance leg's (femur, knee) and the swing leg's angles (rad),
    the torso (if any) upright, and ``rates`` (rad/s, per leg: (femur, knee)) or none."""
    n = model.n_angles
    z = np.zeros(2 * n)
    for leg, values in ((stance, stance_angles), (other_leg(stance), swing_angles)):
        for coordinate, value in zip(leg_joints(leg), values, strict=True):
            z[angle_index(coordinate)] = value
    if model.has_torso:
        z[angle_index(TORSO)] = math.pi / 2
    for leg, values in (rates or {}).items():
        for coordinate, value in zip(leg_joints(leg), values, strict=True):
            z[n + angle_index(coordinate)] = value
    return z


def _values(model, guard, stance, states, slope=0.0):
    return [float(guard.value(signals_at(model, stance, z, slope=slope))) for z in states]


def _crossing(model, guard, stance, states):
    """The guard's values at three states (before, on, past its surface), asserted
    positive, zero and negative: the crossing is where the guard says it is."""
    before, on, past = _values(model, guard, stance, states)
    assert before > 0 and abs(on) < ZERO and past < 0
    return before, on, past


def _assert_failure(model, guard, stance, state, kind, text):
    """``guard`` raises the failure ``kind`` and describes ``state`` (past it) as
    ``text``."""
    assert guard.kind == kind
    assert guard.describe(signals_at(model, stance, state)) == text


# ---------------------------------------------------------------------- heelstrike
@pytest.mark.parametrize("stance", STANCES)
def test_heelstrike_guard_is_the_swing_foot_height(stance):
    """Compass gait, stance leg behind the hip at -alpha: the swing foot (point feet,
    legs of length L) is L (cos alpha - cos phi) above the ground at swing angle phi, on
    it at phi = alpha (the legs are mirror images), below it nearer mid-stance."""
    model = compass_model()
    guard, length = _guard(model, "heelstrike"), model.params.leg_length
    assert guard.kind is None and guard.direction == -1 and guard.terminal
    phis = (1.1 * ALPHA, ALPHA, 0.9 * ALPHA)
    states = [_z(model, stance, (-ALPHA, 0.0), (phi, 0.0)) for phi in phis]
    above, _, below = _crossing(model, guard, stance, states)
    assert above == pytest.approx(length * (math.cos(ALPHA) - math.cos(phis[0])), rel=1e-12)
    s = signals_at(model, stance, states[1])
    assert guard.describe(s) == (f"swing foot reached the ground "
                                 f"{2 * length * math.sin(ALPHA) * 1000:.1f} mm ahead of "
                                 "the stance foot")
    # behind the stance foot, or level with it, is not ahead
    for ahead, side in ((-0.0123, "behind"), (0.0, "behind")):
        assert guard.describe(s._replace(swing_ahead=ahead)) == (
            f"swing foot reached the ground {abs(ahead) * 1000:.1f} mm {side} the stance foot")
    # the reverse guard watches the foot come back up through the ground
    reverse = guard.reversed("swing_foot_up")
    assert (reverse.name, reverse.signal, reverse.limit, reverse.kind) == (
        "swing_foot_up", guard.signal, guard.limit, None)
    assert reverse.value(s) == -guard.value(s)
    assert float(reverse.value(signals_at(model, stance, states[2]))) > 0


# ---------------------------------------------------------------------- hip low
@pytest.mark.parametrize("stance", STANCES)
def test_hip_low_guard_at_the_fall_height(stance):
    """Compass gait on its point foot: the hip is L cos(theta) high at stance angle
    theta, so it reaches fall_height x L at theta = acos(fall_height)."""
    model = compass_model()
    guard, length = _guard(model, "hip_low"), model.params.leg_length
    theta = math.acos(CONFIG.fall_height)
    thetas = (0.9 * theta, theta, 1.1 * theta)
    states = [_z(model, stance, (th, 0.0), (0.0, 0.0)) for th in thetas]
    high, _, low = _crossing(model, guard, stance, states)
    assert low == pytest.approx(length * (math.cos(thetas[2]) - CONFIG.fall_height), rel=1e-12)
    _assert_failure(model, guard, stance, states[2], FALL,
                    f"hip height {length * math.cos(thetas[2]):.3f} m below "
                    f"{CONFIG.fall_height * length:.3f} m")


# ---------------------------------------------------------------------- knees
@pytest.mark.parametrize("stance", STANCES)
def test_stance_knee_guard_at_the_buckle_limit(stance):
    """The stance knee against buckle_deg, whatever the swing knee does (it is held past
    the limit here, so a guard that read the wrong knee would fail)."""
    model = kneed_model()
    guard = _guard(model, "stance_knee_buckle")
    limit, other = math.radians(CONFIG.buckle_deg), math.radians(2 * CONFIG.buckle_deg)
    flexions = (limit - math.radians(1.0), limit, limit + math.radians(1.0))
    states = [_z(model, stance, (0.0, k), (0.0, other)) for k in flexions]
    straighter, _, past = _crossing(model, guard, stance, states)
    # the value is the margin in rad, 1 deg on each side
    assert (straighter, past) == pytest.approx((math.radians(1.0), -math.radians(1.0)),
                                               rel=1e-9)
    _assert_failure(model, guard, stance, states[2], KNEE_BUCKLE,
                    f"stance knee flexed to {CONFIG.buckle_deg + 1:.1f} deg "
                    f"(limit {CONFIG.buckle_deg:g} deg)")


@pytest.mark.parametrize("stance", STANCES)
def test_swing_knee_guard_at_the_knee_range(stance):
    """The swing knee against the knee's flexion range, the stance knee straight."""
    model = kneed_model()
    guard = _guard(model, "swing_knee_range")
    top = model.params.knee.range_deg[1]
    flexions = [math.radians(top + d) for d in (-1.0, 0.0, 1.0)]
    states = [_z(model, stance, (0.0, 0.0), (0.0, k)) for k in flexions]
    inside, _, past = _crossing(model, guard, stance, states)
    assert (inside, past) == pytest.approx((math.radians(1.0), -math.radians(1.0)), rel=1e-9)
    _assert_failure(model, guard, stance, states[2], KNEE_BUCKLE,
                    f"swing knee flexed past the knee's range ({top:.0f} deg)")


# ---------------------------------------------------------------------- foot contour
@pytest.mark.parametrize("stance", STANCES)
@pytest.mark.parametrize("edge", ["off_heel", "off_toe"])
def test_contour_guards_at_the_ends_of_the_sole(stance, edge):
    """The ground normal is at beta = -pi/2 - (tibia angle) in the tibia frame: a tibia
    tilted forward rolls the contact back to the heel (beta_lo), tilted back to the toe
    (beta_hi). Tibia angles that put beta on each end of the sole's normal range."""
    model = kneed_model()
    guard = _guard(model, edge)
    lo, hi = model.foot.beta_range
    end, inward = (lo, 1.0) if edge == "off_heel" else (hi, -1.0)
    betas = [end + inward * math.radians(1.0), end, end - inward * math.radians(1.0)]
    states = [_z(model, stance, (-math.pi / 2 - beta, 0.0), (0.0, 0.0)) for beta in betas]
    on_sole, _, off = _crossing(model, guard, stance, states)
    assert (on_sole, off) == pytest.approx((math.radians(1.0), -math.radians(1.0)), rel=1e-9)
    part = "heel" if edge == "off_heel" else "toe"
    _assert_failure(model, guard, stance, states[2], FALL,
                    f"stance foot rolled off its {part}")


# ---------------------------------------------------------------------- foot lifts
@pytest.mark.parametrize("stance", STANCES)
def test_foot_lifts_guard_is_the_normal_force(stance):
    """Compass gait standing straight up (both legs vertical: an equilibrium), turning
    as one rigid body about its stance foot at rate w: the ground carries the weight less
    the centripetal force, N = M g - M y_com w^2, which vanishes at w = sqrt(g / y_com)."""
    model = compass_model()
    guard, p = _guard(model, "foot_lifts"), model.params
    q = model.state_from_reduced(_z(model, stance), stance)[0]
    parts = bodies(p, q)
    weight = p.total_mass * p.gravity
    y_com = sum(m * pos[1] for m, _, pos, _ in parts) / p.total_mass
    w_lift = math.sqrt(p.gravity / y_com)
    rates = (0.0, w_lift, 1.1 * w_lift)
    states = [_z(model, stance, rates={1: (w, 0.0), 2: (w, 0.0)}) for w in rates]
    standing, lifting, flying = _values(model, guard, stance, states)
    # the KKT solve's rounding on forces of order M g = 196 N
    assert standing == pytest.approx(weight, rel=1e-12)
    # level ground unless told otherwise
    assert float(signals_at(model, stance, states[0]).normal_force) == pytest.approx(
        weight, rel=1e-12)
    assert flying < 0 and abs(lifting) < 1e-10 * weight
    assert flying == pytest.approx(weight - p.total_mass * y_com * rates[2] ** 2, rel=1e-10)
    _assert_failure(model, guard, stance, states[2], FALL,
                    "stance foot's normal force turned negative (the foot lifts)")


# ---------------------------------------------------------------------- touchdown
def _touch(model, stance, ahead_sign):
    """Signals with both feet on the ground, the swing foot ahead (+1) or behind (-1)."""
    z = _z(model, stance, (-ahead_sign * ALPHA, 0.0), (ahead_sign * ALPHA, 0.0))
    return signals_at(model, stance, z)


@pytest.mark.parametrize("stance", STANCES)
def test_touchdown_ahead_is_a_heelstrike_and_behind_a_scuff(stance):
    """Compass-gait geometry, judged as a design that checks scuffing would be."""
    model = compass_model()
    step = 2 * model.params.leg_length * math.sin(ALPHA)
    late = 2 * RETOUCH_TIME
    ahead, behind = _touch(model, stance, 1), _touch(model, stance, -1)
    assert ahead.swing_ahead == pytest.approx(step, rel=1e-12)
    kw = {"below": False, "leg_length": model.params.leg_length, "scuff_check": True}
    assert touchdown(ahead, late, **kw) == (HEELSTRIKE, "")
    assert touchdown(behind, late, **kw) == (
        SCUFF, f"swing foot hit the ground {step * 1000:.1f} mm behind the stance foot")
    # right after the impact it is the trailing foot that has not left the ground
    soon = 0.5 * RETOUCH_TIME
    assert touchdown(behind, soon, **kw) == (
        NO_LIFTOFF, f"trailing foot touched the ground again {soon:.3f} s after the impact")


def test_touchdown_passes_through_without_the_scuff_check():
    """The compass-gait convention: crossings behind or near mid-stance pass through (and
    back up again); a step of more than MIN_STEP_FRACTION x L ahead is a heelstrike."""
    model = compass_model()
    length = model.params.leg_length
    assert not model.params.scuff_check
    kw = {"leg_length": length, "scuff_check": False}
    late = 2 * RETOUCH_TIME
    behind, ahead = _touch(model, 1, -1), _touch(model, 1, 1)
    assert touchdown(behind, late, below=False, **kw) == (PASS, "")
    assert touchdown(ahead, late, below=True, **kw) == (PASS, "")  # coming back up
    assert touchdown(ahead, late, below=False, **kw) == (HEELSTRIKE, "")
    # the minimum step, on either side of it and on it, for two leg lengths
    for leg in (length, 0.8):
        kw["leg_length"] = leg
        for factor, outcome in ((0.9, PASS), (1.0, PASS), (1.1, HEELSTRIKE)):
            near = ahead._replace(swing_ahead=factor * MIN_STEP_FRACTION * leg)
            assert touchdown(near, late, below=False, **kw)[0] == outcome


def test_touchdown_level_with_the_stance_foot_or_at_the_retouch_time_is_a_scuff():
    """Boundaries with the scuff check: a swing foot exactly level with the stance foot
    is not ahead, and a touchdown exactly RETOUCH_TIME after the impact is late enough
    to be the swing's."""
    model = compass_model()
    kw = {"below": False, "leg_length": model.params.leg_length, "scuff_check": True}
    behind = _touch(model, 1, -1)
    level = behind._replace(swing_ahead=0.0)
    assert touchdown(level, 2 * RETOUCH_TIME, **kw) == (
        SCUFF, "swing foot hit the ground 0.0 mm behind the stance foot")
    step = -behind.swing_ahead * 1000
    assert touchdown(behind, RETOUCH_TIME, **kw) == (
        SCUFF, f"swing foot hit the ground {step:.1f} mm behind the stance foot")


# ---------------------------------------------------------------------- the set
def test_guard_set_names_kinds_and_order():
    guards = stance_guards(kneed_model(), CONFIG.fall_height, CONFIG.buckle_deg)
    names = [g.name for g in guards]
    assert names[0] == "heelstrike" and len(set(names)) == len(names)
    assert all(g.kind in FAILURES for g in guards[1:]) and guards[0].kind is None
    assert {g.signal for g in guards} <= set(Signals._fields)
    assert Signals._fields[:len(EVENTS)] == EVENTS
    assert all(g.direction == -1 and g.terminal for g in guards)


@pytest.mark.parametrize("stance", STANCES)
def test_event_vector_components_are_what_their_names_say(stance):
    """Against independent kinematics (physics_support) at random kneed states."""
    model, rng = kneed_model(), np.random.default_rng(7)
    swing = other_leg(stance)
    for _ in range(5):
        z = np.concatenate([rng.uniform(-0.4, 0.4, model.n_angles),
                            rng.uniform(-1.0, 1.0, model.n_angles)])
        z[angle_index(TORSO)] = math.pi / 2
        q = model.state_from_reduced(z, stance, rng.uniform(-1, 1))[0]
        s = signals_at(model, stance, z)
        f, k = leg_joints(stance)
        foot, ground = contact_point(model, q, swing), contact_point(model, q, stance)
        expected = {"swing_height": foot[1], "swing_ahead": foot[0] - ground[0],
                    "hip_height": q[HIP_Y], "stance_knee": q[k],
                    "stance_normal": -math.pi / 2 - (q[f] - q[k])}
        beta_swing = -math.pi / 2 - (q[leg_joints(swing)[0]] - q[leg_joints(swing)[1]])
        lo, hi = model.foot.beta_range
        if not lo <= beta_swing <= hi:  # the lowest point is then the sole's end
            expected.pop("swing_height"), expected.pop("swing_ahead")
        for name, value in expected.items():
            # closed-form kinematics on both sides: rounding only
            assert getattr(s, name) == pytest.approx(value, abs=1e-12), name
        assert s.swing_knee == q[leg_joints(swing)[1]]


@pytest.mark.parametrize("stance", STANCES)
def test_guards_are_casadi_expressions_of_the_state(stance):
    """The same guard definitions on CasADi symbols give the numeric values (so
    generated code can evaluate exactly these guards)."""
    model, rng = kneed_model(), np.random.default_rng(8)
    guards = stance_guards(model, CONFIG.fall_height, CONFIG.buckle_deg)
    z, u, a = ca.SX.sym("z", 2 * model.n_angles), ca.SX.sym("u", model.n), ca.SX.sym("a")
    s = stance_signals(model.events_z[stance](z), z, model.grf[stance](z, u, a), stance)
    values = ca.Function("guards", [z, u, a], [ca.vertcat(*(g.value(s) for g in guards))])
    for _ in range(3):
        zz = np.concatenate([rng.uniform(-0.4, 0.4, model.n_angles),
                             rng.uniform(-1.0, 1.0, model.n_angles)])
        uu = rng.normal(0.0, 5.0, model.n)
        numeric = signals_at(model, stance, zz, uu, -0.02)
        expected = [float(g.value(numeric)) for g in guards]
        # compiled and interpreted evaluations of the same expressions: rounding only
        np.testing.assert_allclose(np.asarray(values(zz, uu, -0.02)).ravel(), expected,
                                   rtol=1e-10, atol=1e-10)
