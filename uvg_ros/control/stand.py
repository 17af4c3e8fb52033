"""Holding a standing posture in double support: the static torques plus a PD.

The holding torques (``gait.standing.holding``: the least-squares torques of the static
double-support family) balance gravity at the posture; the PD on the four motor joints'
relative angles (B^T q, the angles the encoders read) pulls a perturbed or still moving
biped back to it, the derivative term damping what a landing leaves. The output is
clipped to the motors' limit.
"""

from __future__ import annotations

import numpy as np

from uvg_ros.model.equations import BipedModel
from uvg_ros.sim.controller import State

#: N m/rad and N m s/rad on each motor joint: stiff against the robot's ~0.5-1 N m/deg of
#: gravity moments at the posture, damped near critically for the legs' inertia.
STAND_KP, STAND_KD = 200.0, 12.0


class StandController:
    """``torques(state)`` = holding + kp (B^T q_ref - B^T q) - kd B^T dq, clipped to
    +-``torque_limit``; evaluated continuously (``period`` 0) by the double-support
    integrator."""

    def __init__(self, model: BipedModel, q_ref, holding, kp: float = STAND_KP,
                 kd: float = STAND_KD, torque_limit: float = 50.0, period: float = 0.0):
        self.B = np.asarray(model.actuation, float)
        self.joints_ref = self.B.T @ np.asarray(q_ref, float)
        self.holding = np.asarray(holding, float)
        self.kp, self.kd, self.limit, self.period = kp, kd, torque_limit, period

    def torques(self, state: State) -> np.ndarray:
        q, dq = np.asarray(state.q, float), np.asarray(state.dq, float)
        tau = self.holding + self.kp * (self.joints_ref - self.B.T @ q) \
            - self.kd * (self.B.T @ dq)
        return np.clip(tau, -self.limit, self.limit)
