"""Tracking a transient plan: its torques plus a PD on its states.

A plan (``optim.transient.TransientPlan``) is one step with leg 1 in stance; on a
step with leg 2 in stance the state is relabelled first (``model.relabel``) and the
torques back. The PD acts on the four motor joints' relative angles and rates
(B^T q, B^T dq) against the plan's at the same time since ``t_start``, both hip
joints' references shifted in proportion to the hip's error (``TRACK_BALANCE``); past
the plan's end its last node is held, the swing foot turned down (``LOWER_RATE``).
This is the alternative to NMPC on a non-periodic plan (``control.nmpc`` tracks a
periodic ``ToptSolution``); docs/robot.md gives what it achieves.
"""

from __future__ import annotations

import numpy as np

from uvg_ros.model import relabel
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import JOINTS, leg_joints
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
#: rad/s: past a plan's end the swing hip's reference turns the swing foot down at this
#: rate (~4 cm/s at the foot): a stopping plan lands at rest with the foot on the ground,
#: where a held last node would leave it hovering a tracking error above it.
LOWER_RATE = 0.05


#: The swing femur's coordinate (leg 2 swings in the plan's frame).
SWING_FEMUR = leg_joints(2)[0]


class PlanTracker:
    """``torques(state)`` = u_plan(t) + kp (B^T (q_plan - q) + balance shift) + kd B^T
    (dq_plan - dq), clipped to +-``torque_limit``, held for ``period`` s."""

    def __init__(self, model: BipedModel, plan: TransientPlan, t_start: float,
                 kp: float = TRACK_KP, kd: float = TRACK_KD, torque_limit: float = 50.0,
                 period: float = 0.001, balance: tuple[float, float] = TRACK_BALANCE,
                 lower_rate: float = LOWER_RATE):
        self.model, self.plan, self.t_start = model, plan, float(t_start)
        self.balance, self.lower_rate = balance, lower_rate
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
        late = state.t - self.t_start - self.plan.period
        if late > 0 and self.lower_rate > 0:
            q = self.model.state_from_reduced(z, 1)[0]
            slope = float(np.asarray(self.model.swing_foot_jacobian[1](q))[1, SWING_FEMUR])
            error[2] -= np.sign(slope) * self.lower_rate * late
        rate_error = self.Bj.T @ (z_ref[na:] - z[na:])
        tau = np.clip(u_ref + self.kp * error + self.kd * rate_error, -self.limit, self.limit)
        return relabel.motors(tau) if state.stance == 2 else tau
