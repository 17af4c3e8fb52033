"""The metrics of a level-ground walk, whatever controller walked it.

``walk_metrics`` measures speed, step period and COT (eq. 25) over whole steps after a
transient, the torso's range and each motor's peak torque; the replication error
against a passive gait needs that gait and is added by ``gait.walk.report``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uvg_ros.metrics.clearance import trajectory_clearance
from uvg_ros.metrics.cot import trajectory_cot
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import MOTOR_NAMES, TORSO
from uvg_ros.sim.simulator import Trajectory

#: Steps discarded before measuring a converged gait (transient from the start).
SETTLE_STEPS = 5


@dataclass
class WalkReport:
    """What a walk did: status and whole steps completed, speed m/s, step period s, COT
    (eq. 25) and ``cot_theory`` = sin|a*| (NaN without a*), torso angle deg
    {mean, min, max} (empty without torso), max |torque| N m per motor name, the
    replication error deg (None without a passive gait), the swing foot's clearance
    ``min_clearance_m`` over the measured steps (``metrics.clearance``: the highest
    mid-step-peaking sine floor it clears, m), the failure detail, the trajectory and
    controller-specific ``extra`` entries (summary-ready)."""

    status: str
    steps_completed: int
    speed_mps: float
    step_period_s: float
    cot: float
    cot_theory: float
    torso_deg: dict
    max_torque_nm: dict
    replication_error_deg: float | None
    min_clearance_m: float = math.nan
    detail: str = ""
    trajectory: Trajectory | None = field(default=None, repr=False)
    extra: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """The report without its trajectory, ``extra`` merged in (NaN kept: pass it
        through ``io.jsonsafe.plain`` for JSON)."""
        out = {k: getattr(self, k) for k in (
            "status", "steps_completed", "speed_mps", "step_period_s", "cot", "cot_theory",
            "torso_deg", "max_torque_nm", "replication_error_deg", "min_clearance_m",
            "detail")}
        out.update(self.extra)
        return out


def walk_metrics(model: BipedModel, traj: Trajectory, a_star: float | None = None,
                 settle_steps: int = SETTLE_STEPS) -> WalkReport:
    """Metrics of a level-ground run of ``model``: whole steps after ``settle_steps``
    when there are more than ``settle_steps + 1``, else all whole steps; ``a_star``
    (rad) sets ``cot_theory``. No replication error (see ``gait.walk.report``)."""
    n_steps = len(traj.steps)
    first = settle_steps if n_steps > settle_steps + 1 else 0
    speed = period = cot = clearance = math.nan
    if n_steps - first >= 1:
        clearance = trajectory_clearance(model, traj, first, n_steps)
        energy = trajectory_cot(model, traj, first, n_steps)
        cot = energy["cot"]
        speed = energy["distance_m"] / energy["duration_s"]
        period = energy["duration_s"] / (n_steps - first)
    torso = {}
    if model.has_torso and len(traj.t):
        th = np.degrees(traj.q[:, TORSO])
        torso = {"mean": float(th.mean()), "min": float(th.min()), "max": float(th.max())}
    max_tau = {name: float(np.max(np.abs(traj.tau[:, i]))) if len(traj.t) else 0.0
               for i, name in enumerate(MOTOR_NAMES)}
    detail = traj.failure.detail if traj.failure else ""
    return WalkReport(traj.status, n_steps, speed, period, cot,
                      math.sin(abs(a_star)) if a_star is not None else math.nan,
                      torso, max_tau, None, clearance, detail, traj)

