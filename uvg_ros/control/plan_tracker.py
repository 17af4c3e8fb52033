"""Tracking a transient plan: its torques plus a PD on its states.

A plan (``optim.transient.TransientPlan``) is one step with leg 1 in stance; on a
step with leg 2 in stance the state is relabelled first (``model.relabel``) and the
torques back. The PD acts on the four motor joints' relative angles and rates
(B^T q, B^T dq) against the plan's at the same time since ``t_start``, both hip
joints' references shifted in proportion to the hip's error (``TRACK_BALANCE``); past
the plan's end its last node is held. This is the justified alternative to NMPC on a non-periodic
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
#: rad/m and rad s/m: the hip joints' reference shifted by these times the hip's
#: position and speed error (stance foot frame). The body's pitch over the stance foot
#: is not actuated: without it the hip's error on the stopping plan doubles every
#: ~0.19 s (an inverted pendulum's sqrt(l/g)) from 0.1 mm to 0.2 m over the 2 s step;
#: with it, it stays within 1 mm (benchmarks/rest_to_rest.py). The torso turning against
#: the legs moves the centre of mass back under the hip.
TRACK_BALANCE = (60.0, 6.0)


class PlanTracker:
    """``torques(state)`` = u_plan(t) + kp (B^T (q_plan - q) + balance shift) + kd B^T
    (dq_plan - dq), clipped to +-``torque_limit``, held for ``period`` s."""

    def __init__(self, model: BipedModel, plan: TransientPlan, t_start: float,
                 kp: float = TRACK_KP, kd: float = TRACK_KD, torque_limit: float = 50.0,
                 period: float = 0.001, balance: tuple[float, float] = TRACK_BALANCE):
        self.model, self.plan, self.t_start = model, plan, float(t_start)
        self.balance = balance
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
        if any(self.balance):
            (q, dq), (q_ref, dq_ref) = (self.model.state_from_reduced(z, 1),
                                        self.model.state_from_reduced(z_ref, 1))
            shift = self.balance[0] * (q[0] - q_ref[0]) + self.balance[1] * (dq[0] - dq_ref[0])
            error[[0, 2]] += shift
        rate_error = self.Bj.T @ (z_ref[na:] - z[na:])
        tau = np.clip(u_ref + self.kp * error + self.kd * rate_error, -self.limit, self.limit)
        return relabel.motors(tau) if state.stance == 2 else tau
