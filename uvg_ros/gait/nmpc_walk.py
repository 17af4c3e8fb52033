"""NMPC walks: the one ``walk`` from the reference's start state, and how closely the
run tracked the reference.

``walk_nmpc`` runs an ``NmpcController`` with ``gait.walk.walk`` on the reference's
slope and reports like any walk (COT over all whole steps: the run starts on the
reference, there is no transient to discard), with extras: the NMPC summary, the
tracking errors, the reference's own figures and ``cot_window``.

``cot_window`` is the one COT window for every controller (paper §IV: 10 consecutive
steps): steps ``SETTLE_STEPS`` + 1 .. ``SETTLE_STEPS`` + 10 of a run (the same settling
rule as the UVG walk's report), eq. 25 (absolute motor power) and the net-work COT
side by side.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from uvg_ros.control.nmpc import NmpcController
from uvg_ros.gait.walk import report, walk
from uvg_ros.metrics.cot import trajectory_cot
from uvg_ros.metrics.walk_report import SETTLE_STEPS, WalkReport
from uvg_ros.model import relabel
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import JOINTS
from uvg_ros.optim.solution import ToptSolution
from uvg_ros.optim.verify import initial_full_state
from uvg_ros.sim.simulator import SimConfig, Trajectory


@dataclass
class TrackingErrors:
    """A run against its reference, re-indexed at each heelstrike (time since it): max
    |angle error| deg and |rate error| deg/s over the run, RMS angle error deg, max
    |angle error| deg per step (NaN figures and no steps when no sample was in a step)."""

    max_angle_error_deg: float = math.nan
    max_rate_error_deg_s: float = math.nan
    rms_angle_error_deg: float = math.nan
    per_step_max_angle_error_deg: list[float] = field(default_factory=list)

    def summary(self) -> dict:
        return asdict(self)


def tracking_errors(model: BipedModel, ref: ToptSolution, traj: Trajectory) -> TrackingErrors:
    """The state tracking error of ``traj`` (a run of ``model``) against ``ref``."""
    W = relabel.minimal(model.n_angles)
    na = model.n_angles
    starts = [traj.t[0] if len(traj.t) else 0.0] + [e.time for e in traj.steps]
    per_step, sq, count, worst_rate = [], 0.0, 0, 0.0
    for k, t0 in enumerate(starts):
        t1 = starts[k + 1] if k + 1 < len(starts) else math.inf
        mask = (traj.t >= t0) & (traj.t < t1)
        if k > 0:  # the event sample at t0 is post-impact, of the new stance
            mask &= traj.stance == traj.steps[k - 1].new_stance
        if not mask.any():
            continue
        z = np.hstack([traj.q[mask, JOINTS], traj.dq[mask, JOINTS]])
        flip = traj.stance[mask] == 2
        z[flip] = z[flip] @ W.T
        zr = np.array([ref.interp(t - t0)[0] for t in traj.t[mask]])
        err = np.degrees(np.abs(z - zr))
        angle, rate = err[:, :na], err[:, na:]
        per_step.append(float(angle.max()))
        worst_rate = max(worst_rate, float(rate.max()))
        sq += float((angle ** 2).sum())
        count += angle.size
    if not per_step:
        return TrackingErrors()
    return TrackingErrors(max(per_step), worst_rate, math.sqrt(sq / count), per_step)


#: Steps in the COT window (paper §IV: "the COT for 10 consecutive steps").
COT_WINDOW_STEPS = 10


def cot_window(model: BipedModel, traj: Trajectory, settle: int = SETTLE_STEPS,
               count: int = COT_WINDOW_STEPS) -> dict | None:
    """COT over whole steps ``settle`` .. ``settle + count`` of ``traj`` (None if the
    run has fewer): eq. 25 ("cot", absolute power), net motor work over M g distance
    ("cot_net"), distance m, duration s, mean speed m/s and the window's step range."""
    if len(traj.steps) < settle + count:
        return None
    out = trajectory_cot(model, traj, settle, settle + count)
    t0, t1 = traj.t[0] if settle == 0 else traj.steps[settle - 1].time, \
        traj.steps[settle + count - 1].time
    mask = (traj.t >= t0) & (traj.t <= t1)
    power = np.sum(traj.tau[mask] * (traj.dq[mask] @ model.actuation), axis=1)
    net = float(np.trapezoid(power, traj.t[mask]))
    mg = model.params.total_mass * model.params.gravity
    return {"cot": out["cot"], "cot_net": net / (mg * out["distance_m"]),
            "distance_m": out["distance_m"], "duration_s": out["duration_s"],
            "speed_mps": out["distance_m"] / out["duration_s"],
            "first_step": settle + 1, "last_step": settle + count}


def walk_nmpc(model: BipedModel, controller: NmpcController, steps: int, initial=None,
              config: SimConfig | None = None, reference_file: str = "") -> WalkReport:
    """``steps`` steps of ``model`` under ``controller`` on its reference's slope, from
    the reference's start state unless ``initial`` (q, dq, stance). The report's
    ``extra``: "nmpc" (controller summary), "tracking" (``TrackingErrors``) and
    "reference" (its file, speed m/s, step period s, cost, open-loop COT, N)."""
    ref = controller.ref
    start = initial if initial is not None else initial_full_state(model, ref)
    traj = walk(model, controller, start, steps, ref.settings.slope, config)
    rep = report(model, traj, settle_steps=0)
    rep.extra = {"nmpc": controller.summary(),
                 "tracking": tracking_errors(model, ref, traj).summary(),
                 "reference": {"file": str(reference_file), "speed_mps": ref.speed,
                               "step_period_s": ref.period, "cost": ref.cost,
                               "cot_open_loop": ref.cot_open_loop,
                               "cot_net_open_loop": ref.cot_net_open_loop, "N": ref.N},
                 "cot_window": cot_window(model, traj)}
    return rep
