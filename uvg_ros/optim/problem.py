"""Problem 16 of the paper (§III.A): the cost and the constraints of one periodic step,
each a small named function, combined in one place (``build``).

One step of the active biped, leg 1 in stance, on the trapezoidal transcription
``collocation.StepTranscription`` (dynamics eq. 15 at the nodes, periodicity through
the heelstrike map and the leg swap, eqs. 17-19)::

    minimise   J = integral_0^T |tau(t)|^2 dt        (trapezoid; tau = 4 motor torques,
                                                      N m; the torso's -(u1f+u2f) is
                                                      their reaction, not an input)
    subject to (x_h(T) - x_h(0)) / T = v             eq. 20, speed        cst_speed
               y_swing(t_k) >= c sin(pi k / N)       eq. 21, 0 < k < N    cst_clearance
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
from uvg_ros.optim.collocation import StepTranscription
from uvg_ros.optim.solution import ToptError, ToptSettings


def cost(st: StepTranscription):
    """Trapezoid of |tau|^2 over the step (N^2 m^2 s)."""
    U = st.U
    if U is None:
        raise ToptError("the TOPT cost needs the actuated transcription")
    return sum(st.h / 2 * (ca.sumsqr(U[:, k]) + ca.sumsqr(U[:, k + 1])) for k in range(st.N))


def cst_speed(opti, st, s: ToptSettings):
    """Eq. 20: the hip's mean speed over the step is ``s.speed`` (m/s), a parameter of
    the NLP (``st.speed_value``) so that one built problem serves every speed."""
    st.speed_value = opti.parameter()
    opti.set_value(st.speed_value, s.speed)
    opti.subject_to(st.speed == st.speed_value)


def cst_clearance(opti, st, s: ToptSettings):
    """Eq. 21: the swing foot above a floor peaking at ``s.clearance`` (m) mid-step."""
    # The swing foot leaves the ground at k=0 and lands at k=N; a sine-shaped floor
    # keeps it clear in between without demanding an instant lift.
    for k in range(1, st.N):
        opti.subject_to(st.swing_height(k) >= s.clearance * math.sin(math.pi * k / st.N))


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


def cst_kneecaps(opti, st, s: ToptSettings):
    """Rigid kneecaps as a scheduled contact (``st.locks``, (2, N+1) bool, KNEES order,
    from the seed; both knees on their caps at T): at a node where a knee is on its
    cap the cap torque pushes (>= 0) and holds it (no knee acceleration; at the first
    node of each stretch on the cap also angle = cap and rate = 0, unless that is node
    0, which the impact fixes); elsewhere the cap torque is zero. The knee thus
    reaches its cap at zero rate: no knee strike inside the step. Nothing for
    compliant caps (their torque is in the model's C)."""
    if st.L is None:
        return
    engage = knee_lower_bound(st.model, s)
    na = st.model.n_angles
    for col, knee in enumerate(KNEES):
        mask = st.locks[col]
        for k in range(st.N + 1):
            lam = st.L[col, k]
            if not mask[k]:
                opti.subject_to(lam == 0)
                continue
            opti.subject_to(lam >= 0)
            opti.subject_to(st.f[k][na + knee - JOINTS.start] == 0)
            if k > 0 and not mask[k - 1]:
                opti.subject_to(st.angle(knee)[k] == engage)
                opti.subject_to(st.rate(knee)[k] == 0)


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
    J = cost(st)
    opti.minimize(J)
    # rows of opti.g per constraint group: the transcription's own (dynamics,
    # periodicity) first, then one group per cst_* function
    st.groups = {"dynamics": (0, opti.ng)}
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
