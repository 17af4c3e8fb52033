"""Problem 16 of the paper (§III.A): the cost and the constraints of one periodic step,
each a small named function, combined in one place (``build``).

One step of the active biped, leg 1 in stance, on the trapezoidal transcription
``collocation.StepTranscription`` (dynamics eq. 15 at the nodes, periodicity through
the heelstrike map and the leg swap, eqs. 17-19)::

    minimise   J = integral_0^T |tau(t)|^2 dt        "effort" (eq. 16; trapezoid; tau =
                                                      4 motor torques, N m; the torso's
                                                      -(u1f+u2f) is their reaction)
           or  J = (integral sum_i |tau_i w_i| dt    "cot" (eq. 25 of the step, its
                    + eps integral |tau|^2 dt)        distance d = x_h(T) - x_h(0);
                   / (M g d)                          cot_cost)
    subject to (x_h(T) - x_h(0)) / T = v             eq. 20, speed        cst_speed
               y_swing(t) >= c sin(pi t / T)         eq. 21, on the       cst_clearance
                                                      interpolant, 0 < t < T
               knee_min <= th_1k, th_2k <= knee_max  eqs. 22-23 relaxed   cst_knees
               y_swing(T) = 0, swing foot ahead      heelstrike at T      cst_heelstrike
               trailing foot lifts off                                    cst_liftoff
               stance normal force > 0, stance foot on its contour        cst_stance_foot
               both knees locked in the impact (as the simulator decides) cst_impact_locks
               bounds on angles, rates, torques and T                     cst_bounds

Each ``cst_*(opti, st, s)`` adds its constraints to ``opti`` for the transcription
``st`` under the settings ``s`` (``solution.ToptSettings``).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import JOINTS, KNEES, TORSO, leg_joints
from uvg_ros.optim.collocation import SWING_HEIGHT, StepTranscription
from uvg_ros.optim.solution import ToptError, ToptSettings

#: What TOPT may minimise (``ToptSettings.objective``).
OBJECTIVES = ("effort", "cot")


def cost(st: StepTranscription):
    """Trapezoid of |tau|^2 over the step (N^2 m^2 s)."""
    U = st.U
    if U is None:
        raise ToptError("the TOPT cost needs the actuated transcription")
    return sum(st.h / 2 * (ca.sumsqr(U[:, k]) + ca.sumsqr(U[:, k + 1])) for k in range(st.N))


def motor_rates(model: BipedModel, z):
    """Relative joint rates (4,) rad/s the motors act on at minimal state z, as
    ``BipedModel.joint_rates`` (B^T dq; B has no rows on the hip's coordinates)."""
    B = ca.DM(np.asarray(model.actuation)[JOINTS.start:])
    return B.T @ z[model.n_angles:]


def cot_cost(opti, st: StepTranscription, s: ToptSettings):
    """Eq. 25 of the step, smooth: at each of ``s.cot_samples`` points per interval of
    the interpolant (nodes included) and each motor, slacks p+, p- >= 0 with p+ - p- =
    tau omega (omega as ``motor_rates``); the absolute work is Simpson's rule of
    sum(p+ + p-) over those points (J), |tau omega| where one slack of each pair is
    zero, which any optimum makes so (lowering both lowers J). Simpson's rule because
    on the interpolant (tau linear, omega quadratic) each interval's power is a cubic:
    exact where it keeps its sign (the trapezoid is not), the kinks where it changes
    sign the only error (docs/topt_nmpc.md, "The cot objective"). Plus ``s.cot_regulariser``
    times the effort (N^2 m^2 s), all over M g d. Sets ``st.work`` (J), ``st.effort``
    and the slacks ``st.power_plus``, ``st.power_minus`` and products ``st.power``."""
    if s.cot_samples < 4 or s.cot_samples % 2:
        raise ToptError(f"cot_samples must be even and >= 4 (got {s.cot_samples})")
    points = st.samples(s.cot_samples)
    power = ca.horzcat(*[u * motor_rates(st.model, z) for _, z, u in points])
    plus, minus = opti.variable(*power.shape), opti.variable(*power.shape)
    opti.subject_to(ca.vec(plus - minus - power) == 0)
    opti.subject_to(ca.vec(plus) >= 0)
    opti.subject_to(ca.vec(minus) >= 0)
    weights = ca.DM(simpson_weights(power.shape[1])).T * (st.h / s.cot_samples)
    st.work = ca.sum2(ca.sum1(plus + minus) * weights)
    st.effort = cost(st)
    st.power, st.power_plus, st.power_minus = power, plus, minus
    p = st.model.params
    return (st.work + s.cot_regulariser * st.effort) / (p.total_mass * p.gravity
                                                         * st.hip_advance)


def simpson_weights(points: int) -> np.ndarray:
    """Composite Simpson weights (in units of the spacing) over an odd number of
    equally spaced points."""
    if points < 3 or points % 2 == 0:
        raise ToptError(f"Simpson's rule needs an odd number of points >= 3 (got {points})")
    weights = np.full(points, 2.0)
    weights[1::2] = 4.0
    weights[[0, -1]] = 1.0
    return weights / 3.0


def seed_power_slacks(opti, st):
    """Initial slacks of the cot objective consistent with the initial guess (p+ the
    positive part of tau omega, p- the negative one): the guess's own cost."""
    if st.power is None:
        return
    power = np.atleast_2d(opti.value(st.power, opti.initial()))
    opti.set_initial(st.power_plus, np.maximum(power, 0.0))
    opti.set_initial(st.power_minus, np.maximum(-power, 0.0))


def objective(opti, st, s: ToptSettings):
    """J of ``s.objective`` (module docstring)."""
    if s.objective == "cot":
        return cot_cost(opti, st, s)
    st.effort = cost(st)
    return st.effort


def cst_speed(opti, st, s: ToptSettings):
    """Eq. 20: the hip's mean speed over the step is ``s.speed`` (m/s), a parameter of
    the NLP (``st.speed_value``) so that one built problem serves every speed."""
    st.speed_value = opti.parameter()
    opti.set_value(st.speed_value, s.speed)
    opti.subject_to(st.speed == st.speed_value)


def cst_clearance(opti, st, s: ToptSettings):
    """Eq. 21: the swing foot above a floor peaking at ``s.clearance`` (m) mid-step, at
    the nodes and ``s.clearance_samples`` points per interval of the interpolant (the
    plan NMPC tracks is the interpolant; a floor at the nodes only lets the foot dip
    between them). ``metrics.clearance`` measures every gait against the same floor."""
    # The swing foot leaves the ground at t=0 and lands at T; a sine-shaped floor
    # keeps it clear in between without demanding an instant lift.
    if s.clearance_samples < 1:
        raise ToptError(f"clearance_samples must be >= 1 (got {s.clearance_samples})")
    events = st.model.events[1]
    for phase, z, _ in st.samples(s.clearance_samples)[1:-1]:
        height = st.swing_height(round(phase * st.N)) if _is_node(phase, st.N) else \
            events(st.model.reconstruct[1](z)[0])[SWING_HEIGHT]
        opti.subject_to(height >= s.clearance * math.sin(math.pi * phase))
    # at the ends, where floor and foot are both on the ground, the floor's slope:
    # the foot rises at least as fast at lift-off and falls as fast at heelstrike
    slope = s.clearance * math.pi / st.T
    opti.subject_to(st.liftoff_speed() >= slope)
    opti.subject_to(st.landing_speed() <= -slope)


def _is_node(phase: float, N: int) -> bool:
    return abs(phase * N - round(phase * N)) < 1e-9


def knee_lower_bound(model: BipedModel, s: ToptSettings) -> float:
    """Lowest knee flexion (rad) TOPT allows: the cap's engage angle for rigid caps
    (eqs. 22-23), ``s.knee_min`` (some hyperextension) for the compliant one."""
    if s.kneecap == "rigid":
        return math.radians(model.params.kneecap.engage_deg) + s.rigid_cap_offset
    return s.knee_min


def cst_knees(opti, st, s: ToptSettings):
    """Eqs. 22-23: both knees at or above ``knee_lower_bound`` and flexed at most
    ``s.knee_max`` (rad)."""
    lo = knee_lower_bound(st.model, s)
    for knee in KNEES:
        opti.subject_to(opti.bounded(lo, st.angle(knee), s.knee_max))


#: A scheduled constraint's bound where its node's schedule parameter is 0: beyond
#: IPOPT's infinity (``nlp_lower_bound_inf`` -1e19), so the row is free there.
FREE = 1e20


def cst_kneecaps(opti, st, s: ToptSettings):
    """Rigid kneecaps as a scheduled contact (``st.locks``, (2, N+1) bool, KNEES order,
    from the seed; both knees on their caps at T): at a node where a knee is on its
    cap the cap torque pushes (>= 0) and holds it (no knee acceleration; at the first
    node of each stretch on the cap also angle = cap and rate = 0, unless that is node
    0, which the impact fixes); elsewhere the cap torque is zero. The knee thus
    reaches its cap at zero rate: no knee strike inside the step. With
    ``s.knee_strike`` a knee whose first node on the cap is N (the heelstrike) may
    arrive there moving towards it: at T it is on the cap (angle = cap) with a rate
    <= 0 and no cap torque yet, and the impact, which locks it (``cst_impact_locks``,
    as the simulator's ``model.heelstrike``), stops it. Nothing for compliant caps
    (their torque is in the model's C).

    The schedule is a parameter of the NLP (``schedule_values``): every row is there at
    every node and a node's 0/1 parameters make it an equality or free (``FREE``), so
    one built problem serves every schedule the local search tries."""
    if st.L is None:
        return
    engage = knee_lower_bound(st.model, s)
    na, N = st.model.n_angles, st.N
    st.held = opti.parameter(len(KNEES), N + 1)      # on the cap, holding it
    st.landed = opti.parameter(len(KNEES), N + 1)    # first node of a stretch held
    st.struck = opti.parameter(len(KNEES))           # reaches its cap moving at T
    for col, knee in enumerate(KNEES):
        held, landed, struck = st.held[col, :], st.landed[col, :], st.struck[col]
        accel = ca.horzcat(*[st.f[k][na + knee - JOINTS.start] for k in range(N + 1)])
        opti.subject_to(opti.bounded(0, st.L[col, :], FREE * held))
        opti.subject_to(opti.bounded(-FREE * (1 - held), accel, FREE * (1 - held)))
        opti.subject_to(opti.bounded(engage - FREE * (1 - landed), st.angle(knee),
                                     engage + FREE * (1 - landed)))
        opti.subject_to(opti.bounded(-FREE * (1 - landed), st.rate(knee),
                                     FREE * (1 - landed)))
        opti.subject_to(opti.bounded(engage - FREE * (1 - struck), st.angle(knee)[N],
                                     engage + FREE * (1 - struck)))
        opti.subject_to(st.rate(knee)[N] <= FREE * (1 - struck))
    set_schedule(opti, st, s, st.locks)


def schedule_values(locks, knee_strike: bool):
    """(held, landed, struck) 0/1 arrays of the cap schedule ``locks`` (2, N+1)
    (``cst_kneecaps``): held where a knee is on its cap but for a strike at T, landed
    at the first node (> 0) of each stretch held, struck where a knee's first node on
    the cap is N and ``knee_strike`` allows it to arrive moving."""
    locks = np.asarray(locks, bool)
    landing = np.zeros_like(locks)
    landing[:, 1:] = locks[:, 1:] & ~locks[:, :-1]
    struck = landing[:, -1] & knee_strike
    held = locks.copy()
    held[:, -1] &= ~struck
    landed = landing & held
    return held.astype(float), landed.astype(float), struck.astype(float)


def set_schedule(opti, st, s: ToptSettings, locks):
    """Put the cap schedule ``locks`` into a problem built with rigid caps."""
    if st.L is None:
        return
    locks = np.asarray(locks, bool)
    if locks.shape != (len(KNEES), st.N + 1) or not locks[:, st.N].all():
        raise ToptError("the cap schedule must be (2, N+1) with both knees on their caps "
                        "at T")
    if bool(locks[1, 0]) == st.release_trailing and s.lock_knees_at_impact:
        raise ToptError("the cap schedule's node 0 differs from the problem's impact")
    st.locks = locks
    held, landed, struck = schedule_values(locks, s.knee_strike)
    opti.set_value(st.held, held)
    opti.set_value(st.landed, landed)
    opti.set_value(st.struck, struck)


def cst_heelstrike(opti, st, s: ToptSettings):
    """The swing foot lands at T, at least ``s.min_step`` (m) ahead of the stance foot."""
    opti.subject_to(st.swing_height(st.N) == 0.0)
    opti.subject_to(st.swing_ahead(st.N) >= s.min_step)


def cst_liftoff(opti, st, s: ToptSettings):
    """The trailing foot leaves the ground after the impact (normal speed, m/s)."""
    opti.subject_to(st.liftoff_speed() >= s.min_liftoff_speed)


def cst_stance_foot(opti, st, s: ToptSettings):
    """The stance foot pushes (normal force, N) and rolls inside its contour (beta, rad)."""
    lo, hi = st.model.foot.beta_range
    for k in range(st.N + 1):
        opti.subject_to(st.grf(k, s.slope)[1] >= s.min_normal_force)
        opti.subject_to(opti.bounded(lo + s.contour_margin, st.stance_beta(k),
                                     hi - s.contour_margin))


def cst_impact_locks(opti, st, s: ToptSettings):
    """The simulator locks a knee in the impact when it is on its cap (within
    ``model.LOCK_TOLERANCE_DEG``) and the lock pushes, releasing locks that would pull
    (``model.heelstrike``); make the planned impact the one it applies. Both knees
    end within the window; with ``st.release_trailing`` the trailing knee's lock
    pulls (impulse <= 0) and the landing knee's pushes, with both and alone; else
    both locks push."""
    if not s.lock_knees_at_impact:
        return
    model = st.model
    window = math.radians(model.params.kneecap.engage_deg + model.LOCK_TOLERANCE_DEG)
    for knee in KNEES:
        opti.subject_to(st.q[st.N][knee] <= window - s.lock_margin)
    trailing, landing = st.impulse[2], st.impulse[3]
    if st.release_trailing:
        opti.subject_to(trailing <= 0)
        opti.subject_to(landing >= 0)
        opti.subject_to(st.impulse_released[2] >= 0)
    else:
        opti.subject_to(st.impulse[2:] >= 0)
    if s.lock_rate is not None:
        # A knee reaching its cap fast exactly at T strikes the cap a little before a
        # heelstrike that comes a little late; slow knees at T avoid that.
        for knee in KNEES:
            opti.subject_to(opti.bounded(-s.lock_rate, st.rate(knee)[st.N], s.lock_rate))


def cst_bounds(opti, st, s: ToptSettings):
    """Bounds on torques (N m), rates (rad/s), femur and torso angles (rad) and T (s)."""
    opti.subject_to(opti.bounded(-s.torque_limit, st.U, s.torque_limit))
    opti.subject_to(opti.bounded(-s.rate_limit, st.Z[st.model.n_angles:, :], s.rate_limit))
    for leg in (1, 2):
        femur = leg_joints(leg)[0]
        opti.subject_to(opti.bounded(-s.femur_limit, st.angle(femur), s.femur_limit))
    opti.subject_to(opti.bounded(-s.torso_limit, st.angle(TORSO), s.torso_limit))
    # T's bounds are parameters (``st.period_value``) like the speed: a fixed-T solve and
    # a free one share the built problem
    st.period_value = opti.parameter(2)
    opti.set_value(st.period_value, list(s.period_bounds))
    opti.subject_to(opti.bounded(st.period_value[0], st.T, st.period_value[1]))


#: The constraints of problem 16, in the order they enter the NLP.
CONSTRAINTS = (cst_speed, cst_clearance, cst_knees, cst_kneecaps, cst_heelstrike,
               cst_liftoff,
               cst_stance_foot, cst_impact_locks, cst_bounds)


def build(model: BipedModel, settings: ToptSettings, N: int, locks=None):
    """(opti, transcription, cost) of problem (16) with N intervals; ``locks`` (2, N+1)
    bool: where each knee is on its rigid cap (``cst_kneecaps``; default both knees
    on their caps at every node but the swing knee's interior ones)."""
    if model.params.torso is None or model.rigid_knees:
        raise ToptError("TOPT needs the active kneed biped (a torso and kneed legs)")
    if settings.kneecap not in ("rigid", "compliant"):
        raise ToptError(f"kneecap must be 'rigid' or 'compliant' (got {settings.kneecap!r})")
    opti = ca.Opti()
    if locks is None:
        locks = np.ones((len(KNEES), N + 1), bool)
        locks[1, 1:N] = False
    locks = np.asarray(locks, bool)
    # Node 0's swing knee is the trailing knee of the impact: off its cap when the
    # impact released it.
    st = StepTranscription(model, settings.slope, N, opti, actuated=True,
                           lock_knees_at_impact=settings.lock_knees_at_impact,
                           rigid_caps=settings.kneecap == "rigid",
                           release_trailing=not locks[1, 0])
    if locks.shape != (len(KNEES), N + 1) or not locks[:, N].all():
        raise ToptError("the cap schedule must be (2, N+1) with both knees on their caps "
                        "at T")
    st.locks = locks
    if settings.objective not in OBJECTIVES:
        raise ToptError(f"objective must be one of {', '.join(OBJECTIVES)} "
                        f"(got {settings.objective!r})")
    start = opti.ng
    J = objective(opti, st, settings)
    opti.minimize(J)
    # rows of opti.g per constraint group: the transcription's own (dynamics,
    # periodicity) first, then one group per cst_* function
    st.groups = {"dynamics": (0, start), "objective": (start, opti.ng)}
    for constraint in CONSTRAINTS:
        start = opti.ng
        constraint(opti, st, settings)
        st.groups[constraint.__name__.removeprefix("cst_")] = (start, opti.ng)
    return opti, st, J


def set_values(opti, st, settings: ToptSettings):
    """Put ``settings``' speed and step-period bounds into a problem ``build`` made for
    settings that differ from them in those two only."""
    opti.set_value(st.speed_value, settings.speed)
    opti.set_value(st.period_value, list(settings.period_bounds))
