"""Level-ground walking of the active biped under a controller, and its metrics.

``initial_state`` maps the passive reference's fixed point at ``a*`` onto the active
biped (torso at its stable equilibrium, at rest); ``walk`` runs the hybrid simulator on
level ground and reports speed, step period, COT (eq. 25, whole steps) against
``sin|a*|``, torso range, torques and how closely the gait replicates the passive one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from uvg_ros.control.uvg import UvgController
from uvg_ros.errors import UvgError
from uvg_ros.gait.poincare import MAP_CONFIG, Gait, find_gait, step_map
from uvg_ros.gait.torso import analyze_torso
from uvg_ros.io.jsonsafe import plain
from uvg_ros.metrics.cot import trajectory_cot
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.params import BipedParams
from uvg_ros.sim.simulator import SimConfig, Simulator, Trajectory

#: Steps discarded before measuring a converged gait (transient from the start).
SETTLE_STEPS = 5


def reference_gait(params: BipedParams, a_star: float, guess=None) -> Gait:
    """Passive fixed point of ``params``' reference biped on slope ``a_star`` (rad)."""
    from uvg_ros.gait.passive import find_passive_gait  # heuristics for a first guess live there

    reference = BipedModel(params.passive_reference())
    if guess is not None:
        return find_gait(reference, a_star, guess)
    return find_passive_gait(reference, a_star)


def initial_state(params: BipedParams, a_star: float, gait: Gait | None = None,
                  torso_angle: float | None = None):
    """(q0, dq0, stance) of the active biped just after a heelstrike of the passive gait
    at ``a_star`` (rad), torso at rest at its stable equilibrium (or ``torso_angle``)."""
    gait = gait or reference_gait(params, a_star)
    reference = BipedModel(params.passive_reference())
    q, dq = reference.state_from_reduced(gait.z, 1)
    if params.torso is None:
        return q, dq, 1
    if torso_angle is None:
        torso_angle = analyze_torso(params, gait).theta_stable
    return np.append(q, torso_angle), np.append(dq, 0.0), 1


def uvg_limit_cycle(params: BipedParams, a_star: float, gait: Gait | None = None) -> Gait:
    """The controlled biped's own period-one gait on level ground under UVG (torso
    included), by Newton on the closed-loop step map from the passive fixed point with
    the torso at rest at its equilibrium. Its eigenvalues are the closed loop's."""
    gait = gait or reference_gait(params, a_star)
    active = BipedModel(params)
    q0, dq0, _ = initial_state(params, a_star, gait)
    z0 = active.reduced_from_state(q0, dq0)
    config = replace(MAP_CONFIG, rtol=1e-10, atol=1e-11)  # the 1 kHz hold costs time
    return find_gait(active, 0.0, z0, controller=UvgController(active, a_star),
                     config=config, tol=1e-8)


@dataclass
class WalkReport:
    status: str
    steps_completed: int
    speed_mps: float
    step_period_s: float
    cot: float
    cot_theory: float
    torso_deg: dict
    max_torque_nm: dict
    replication_error_deg: float | None
    detail: str = ""
    trajectory: Trajectory | None = field(default=None, repr=False)
    extra: dict = field(default_factory=dict)

    def summary(self) -> dict:
        out = {k: getattr(self, k) for k in (
            "status", "steps_completed", "speed_mps", "step_period_s", "cot", "cot_theory",
            "torso_deg", "max_torque_nm", "replication_error_deg", "detail")}
        out.update(self.extra)
        return plain(out)


MOTORS = ("hip1", "knee1", "hip2", "knee2")


def walk(params: BipedParams, a_star: float, steps: int, controller=None,
         initial=None, gait: Gait | None = None, config: SimConfig | None = None,
         settle_steps: int = SETTLE_STEPS) -> WalkReport:
    """Walk ``steps`` steps on level ground; UVG at ``a_star`` unless ``controller``."""
    if steps < 1:
        raise UvgError(f"steps must be >= 1 (got {steps})")
    active = BipedModel(params)
    gait = gait or reference_gait(params, a_star)
    controller = controller or UvgController(active, a_star)
    q0, dq0, stance = initial if initial is not None else initial_state(params, a_star, gait)
    sim = Simulator(active, 0.0, controller, config or SimConfig())
    traj = sim.run(q0, dq0, stance, steps)
    return report(active, traj, a_star, gait, settle_steps)


def report(active: BipedModel, traj: Trajectory, a_star: float | None, gait: Gait | None,
           settle_steps: int = SETTLE_STEPS) -> WalkReport:
    """Metrics of a level-ground run (whole steps after ``settle_steps``, when there
    are enough; else all whole steps)."""
    n_steps = len(traj.steps)
    first = settle_steps if n_steps > settle_steps + 1 else 0
    speed = period = cot = math.nan
    if n_steps - first >= 1:
        energy = trajectory_cot(active, traj, first, n_steps)
        cot = energy["cot"]
        speed = energy["distance_m"] / energy["duration_s"]
        period = energy["duration_s"] / (n_steps - first)
    torso = {}
    if active.has_torso and len(traj.t):
        th = np.degrees(traj.q[:, 6])
        torso = {"mean": float(th.mean()), "min": float(th.min()), "max": float(th.max())}
    max_tau = {name: float(np.max(np.abs(traj.tau[:, i]))) if len(traj.t) else 0.0
               for i, name in enumerate(MOTORS)}
    replication = None
    if gait is not None and n_steps >= 2:
        replication = replication_error_deg(active, traj, gait)
    detail = traj.failure.detail if traj.failure else ""
    return WalkReport(traj.status, n_steps, speed, period, cot,
                      math.sin(abs(a_star)) if a_star is not None else math.nan,
                      torso, max_tau, replication, detail, traj)


def replication_error_deg(active: BipedModel, traj: Trajectory, gait: Gait,
                          samples: int = 50) -> float:
    """Max |joint angle difference| (deg) over the step phase between the last whole
    step of ``traj`` and one step of the passive gait, legs relabelled to stance/swing."""
    reference = BipedModel(active.params.passive_reference())
    passive = step_map(reference, gait.slope, gait.z, keep_trajectory=True).trajectory
    t_start, t_end = traj.steps[-2].time, traj.steps[-1].time
    stance = traj.steps[-2].new_stance
    mask = (traj.t >= t_start) & (traj.t < t_end)
    phase = np.linspace(0, 1, samples, endpoint=False)

    def angles(t, q, st, t0, t1):
        a = q[:, 2:6] if st == 1 else q[:, [4, 5, 2, 3]]
        s = (t - t0) / (t1 - t0)
        return np.column_stack([np.interp(phase, s, a[:, i]) for i in range(4)])

    walked = angles(traj.t[mask], traj.q[mask], stance, t_start, t_end)
    pm = passive.t < passive.steps[0].time
    slope_gait = angles(passive.t[pm], passive.q[pm], 1, passive.t[0], passive.steps[0].time)
    return float(np.degrees(np.max(np.abs(walked - slope_gait))))

