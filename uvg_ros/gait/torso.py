"""Torso design for UVG (paper eqs. 10-12).

Along the passive gait at ``a*`` the UVG femoral torques' negative sum
``u_c = -(u1f + u2f)`` is nearly constant; the torso's gravity torque
``w_c = m_c g r_c cos(th_c)`` balances it where ``cos(th_c*) = u_c / (m_c g r_c)``,
which needs ``m_c g r_c > u_c``. Of the two equilibria the one with ``th_c* < 0`` (4th
quadrant) is stable: there ``d(u_c - w_c)/d th_c = m_c g r_c sin(th_c) < 0``.
(Our torso COM lies ``r_c = torso.com`` from the hip; the paper writes ``l_c``.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvg_ros.control.uvg import UvgLaw
from uvg_ros.errors import UvgError
from uvg_ros.gait.poincare import Gait, passive_step
from uvg_ros.model.names import MOTOR_NAMES
from uvg_ros.model.params import BipedParams


class TorsoCannotBalance(UvgError):
    """m_c g r_c does not exceed max |u_c|: no torso angle balances the motors."""


@dataclass
class TorsoAnalysis:
    """u_c statistics over one passive step (N m), equilibria (rad), margin."""

    u_c_mean: float
    u_c_min: float
    u_c_max: float
    gravity_torque_max: float     # m_c g r_c (N m)
    theta_stable: float           # rad, 4th quadrant
    theta_unstable: float         # rad, 1st quadrant
    margin: float                 # m_c g r_c / max |u_c|
    times: np.ndarray             # s, samples of the step
    u_c: np.ndarray               # N m
    u_femoral: np.ndarray         # (N, 2) u1f, u2f

    def summary(self) -> dict:
        return {
            "u_c_mean_nm": self.u_c_mean, "u_c_min_nm": self.u_c_min,
            "u_c_max_nm": self.u_c_max,
            "torso_gravity_torque_max_nm": self.gravity_torque_max,
            "equilibria": [
                {"theta_deg": math.degrees(self.theta_stable), "stable": True},
                {"theta_deg": math.degrees(self.theta_unstable), "stable": False},
            ],
            "margin": self.margin,
        }


#: Columns of the femoral (hip) motors in the MOTOR_NAMES order: leg1_hip, leg2_hip.
HIP_MOTORS = [MOTOR_NAMES.index("leg1_hip"), MOTOR_NAMES.index("leg2_hip")]


def femoral_reaction(law: UvgLaw, gait: Gait):
    """Along one step of the passive gait ``gait`` (of ``law.reference`` at slope
    ``law.a_star``): times (N,) s from the heelstrike, u_c (N,) N m and the femoral
    torques (N, 2) N m [u1f, u2f] of the UVG law."""
    if abs(gait.slope - law.a_star) > 1e-12:
        raise UvgError(f"the UVG law is for a* = {law.a_star:g} rad but the gait is on "
                       f"{gait.slope:g} rad")
    traj = passive_step(gait)
    # The paper's law alone: the torso damping term (if any) has zero mean on the
    # periodic gait and needs the active torso's rate, which the reference lacks.
    tau = np.array([law.uvg_torques(q, int(st))
                    for q, st in zip(traj.q, traj.stance, strict=True)])
    femoral = tau[:, HIP_MOTORS]
    return traj.t - traj.t[0], -(femoral[:, 0] + femoral[:, 1]), femoral


def analyze_torso(params: BipedParams, law: UvgLaw, gait: Gait) -> TorsoAnalysis:
    """Equilibria and margin of the torso of the active design ``params`` under
    ``law`` along the passive gait ``gait`` (see ``femoral_reaction``).

    Raises TorsoCannotBalance (stating the minimum m_c g r_c) when it cannot balance.
    """
    if params.torso is None:
        raise UvgError("the design has no torso (add a torso: mass, com, inertia, length)")
    times, u_c, femoral = femoral_reaction(law, gait)
    capacity = params.torso.mass * params.gravity * params.torso.com
    worst = float(np.max(np.abs(u_c)))
    if capacity <= worst:
        raise TorsoCannotBalance(
            f"torso cannot balance the hip motors: m_c g r_c = {capacity:.3f} N m but "
            f"max |u_c| = {worst:.3f} N m; need torso.mass * gravity * torso.com > "
            f"{worst:.3f} N m (e.g. torso.com > {worst / (params.torso.mass * params.gravity):.4f}"
            " m at this mass)")
    mean = float(np.mean(u_c))
    theta = math.acos(mean / capacity)
    return TorsoAnalysis(mean, float(u_c.min()), float(u_c.max()), capacity, -theta, theta,
                         capacity / worst, times, u_c, femoral)
