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
               th_1k, th_2k >= 0                     eqs. 22-23           cst_knees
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

from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import KNEES, TORSO, leg_joints
from uvg_ros.optim.collocation import StepTranscription
from uvg_ros.optim.solution import ToptError, ToptSettings


def cost(st: StepTranscription):
    """Trapezoid of |tau|^2 over the step (N^2 m^2 s)."""
    U = st.U
    if U is None:
        raise ToptError("the TOPT cost needs the actuated transcription")
    return sum(st.h / 2 * (ca.sumsqr(U[:, k]) + ca.sumsqr(U[:, k + 1])) for k in range(st.N))


def cst_speed(opti, st, s: ToptSettings):
    """Eq. 20: the hip's mean speed over the step is ``s.speed`` (m/s)."""
    opti.subject_to(st.speed == s.speed)


def cst_clearance(opti, st, s: ToptSettings):
    """Eq. 21: the swing foot above a floor peaking at ``s.clearance`` (m) mid-step."""
    # The swing foot leaves the ground at k=0 and lands at k=N; a sine-shaped floor
    # keeps it clear in between without demanding an instant lift.
    for k in range(1, st.N):
        opti.subject_to(st.swing_height(k) >= s.clearance * math.sin(math.pi * k / st.N))


def cst_knees(opti, st, s: ToptSettings):
    """Eqs. 22-23: both knees off their caps, flexed at most ``s.knee_max`` (rad)."""
    for knee in KNEES:
        opti.subject_to(opti.bounded(0.0, st.angle(knee), s.knee_max))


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
    """The simulator locks a knee in the impact when it is within the lock window and
    the lock pushes (model.heelstrike); make the planned impact the one it applies."""
    if not s.lock_knees_at_impact:
        return
    model = st.model
    window = math.radians(model.params.kneecap.engage_deg + model.LOCK_TOLERANCE_DEG)
    for knee in KNEES:
        opti.subject_to(st.q[st.N][knee] <= window - s.lock_margin)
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
    opti.subject_to(opti.bounded(s.period_bounds[0], st.T, s.period_bounds[1]))


#: The constraints of problem 16, in the order they enter the NLP.
CONSTRAINTS = (cst_speed, cst_clearance, cst_knees, cst_heelstrike, cst_liftoff,
               cst_stance_foot, cst_impact_locks, cst_bounds)


def build(model: BipedModel, settings: ToptSettings, N: int):
    """(opti, transcription, cost) of problem (16) with N intervals."""
    if model.params.torso is None or model.rigid_knees:
        raise ToptError("TOPT needs the active kneed biped (a torso and kneed legs)")
    opti = ca.Opti()
    st = StepTranscription(model, settings.slope, N, opti, actuated=True,
                           lock_knees_at_impact=settings.lock_knees_at_impact)
    J = cost(st)
    opti.minimize(J)
    for constraint in CONSTRAINTS:
        constraint(opti, st, settings)
    return opti, st, J
