"""Tracking a transient plan: its torques plus a PD on its states.

A plan (``optim.transient.TransientPlan``) is one step with leg 1 in stance; on a
step with leg 2 in stance the state is relabelled first (``model.relabel``) and the
torques back. The PD acts on the four motor joints' relative angles and rates
(B^T q, B^T dq) against the plan's at the same time since ``t_start``; past the plan's
end its last node is held. This is the justified alternative to NMPC on a non-periodic
plan (``control.nmpc`` tracks a periodic ``ToptSolution``); the report measures it.
"""

from __future__ import annotations

import numpy as np

from uvg_ros.model import relabel
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import JOINTS
from uvg_ros.optim.transient import TransientPlan
from uvg_ros.sim.controller import State

#: N m/rad and N m s/rad on each motor joint.
TRACK_KP, TRACK_KD = 60.0, 4.0


class PlanTracker:
    """``torques(state)`` = u_plan(t) + kp B^T (q_plan - q) + kd B^T (dq_plan - dq),
    clipped to +-``torque_limit``, held for ``period`` s."""

    def __init__(self, model: BipedModel, plan: TransientPlan, t_start: float,
                 kp: float = TRACK_KP, kd: float = TRACK_KD, torque_limit: float = 50.0,
                 period: float = 0.001):
        self.model, self.plan, self.t_start = model, plan, float(t_start)
        self.kp, self.kd, self.limit, self.period = kp, kd, torque_limit, period
        self.Bj = np.asarray(model.actuation, float)[JOINTS.start:]
        self.na = model.n_angles
        self.W = relabel.minimal(self.na)

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(z, u) of the plan at sim time ``t`` (leg 1 in stance)."""
        return self.plan.at(t - self.t_start)

    def torques(self, state: State) -> np.ndarray:
        z = self.model.reduced_from_state(np.asarray(state.q, float),
                                          np.asarray(state.dq, float))
        if state.stance == 2:
            z = self.W @ z
        z_ref, u_ref = self.reference(state.t)
        na = self.na
        error = self.Bj.T @ (z_ref[:na] - z[:na])
        rate_error = self.Bj.T @ (z_ref[na:] - z[na:])
        tau = np.clip(u_ref + self.kp * error + self.kd * rate_error, -self.limit, self.limit)
        return relabel.motors(tau) if state.stance == 2 else tau
