"""Level-ground walks of the active biped under any controller, and the start of UVG's.

``walk`` runs the hybrid simulator from a given state under a given ``Controller``
(UVG, NMPC, a playback); ``report`` adds to the walk metrics (``metrics.walk_report``)
how closely the gait replicates a passive one. ``uvg_setup`` builds what a UVG walk at
``a*`` needs once: the law on the passive reference biped, the torso design and the
start, the passive fixed point with the torso at rest at its stable equilibrium.
``verified_passive_gait`` keeps solved passive gaits in the design cache, keyed by the
design's fingerprint, so a warm start does not solve the fixed point again.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, replace

import numpy as np

from uvg_ros import progress
from uvg_ros.control.uvg import CompiledUvgController, UvgController, UvgLaw, UvgSettings
from uvg_ros.errors import UvgError
from uvg_ros.gait.passive import find_passive_gait
from uvg_ros.gait.poincare import MAP_CONFIG, Gait, find_gait, passive_step
from uvg_ros.gait.torso import TorsoAnalysis, analyze_torso
from uvg_ros.metrics.walk_report import SETTLE_STEPS, WalkReport, walk_metrics
from uvg_ros.model import relabel
from uvg_ros.model.cache import cache_dir, write_json_atomic
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import fingerprint_sha256, model_fingerprint
from uvg_ros.model.names import leg_joints
from uvg_ros.sim.controller import Controller
from uvg_ros.sim.simulator import SimConfig, Simulator, Trajectory

#: Columns of the leg joints in q, in MOTOR_NAMES order (leg 1 femur, knee, leg 2 ...).
LEG_COLUMNS = [*leg_joints(1), *leg_joints(2)]


def walk(model: BipedModel, controller: Controller | None, initial: tuple, steps: int,
         slope: float = 0.0, config: SimConfig | None = None) -> Trajectory:
    """``steps`` steps of ``model`` on ``slope`` (rad; level by default) under
    ``controller`` (None: passive) from ``initial`` = (q0, dq0, stance)."""
    if steps < 1:
        raise UvgError(f"steps must be >= 1 (got {steps})")
    q0, dq0, stance = initial
    sim = Simulator(model, slope, controller, config or SimConfig())
    with progress.bar("walk", total=steps, unit="steps") as shown:
        try:
            return sim.run(q0, dq0, stance, steps,
                           on_step=lambda e: shown.advance(detail=f"{e.time:.2f} s simulated"))
        except KeyboardInterrupt as stop:
            # a stopped walk keeps what it walked: the trajectory so far rides on the
            # interrupt (``partial_trajectory``) for the caller to report
            stop.partial = sim.trajectory()  # type: ignore[attr-defined]
            raise


def partial_trajectory(stop: BaseException) -> Trajectory | None:
    """The trajectory walked before ``stop`` (a KeyboardInterrupt out of ``walk``), if
    it has a whole step; else None."""
    traj = getattr(stop, "partial", None)
    return traj if traj is not None and traj.steps else None


def report(model: BipedModel, traj: Trajectory, a_star: float | None = None,
           gait: Gait | None = None, settle_steps: int = SETTLE_STEPS) -> WalkReport:
    """The walk metrics of ``traj`` (``metrics.walk_report.walk_metrics``) and, with the
    passive ``gait`` and two whole steps, the replication error against it."""
    rep = walk_metrics(model, traj, a_star, settle_steps)
    if gait is not None and len(traj.steps) >= 2:
        rep.replication_error_deg = replication_error_deg(traj, gait)
    return rep


def initial_state(gait: Gait, torso_angle: float | None = None) -> tuple:
    """(q0, dq0, stance): the passive ``gait``'s state just after a heelstrike (leg 1
    in stance), on its model; with ``torso_angle`` (rad) the active biped's, its torso
    at rest at that angle."""
    q, dq = gait.model.state_from_reduced(gait.z, 1)
    if torso_angle is None:
        return q, dq, 1
    return np.append(q, torso_angle), np.append(dq, 0.0), 1


@dataclass(frozen=True)
class UvgSetup:
    """A UVG walk at ``a* = gait.slope``, built once: the passive gait it replicates
    (of the passive reference model), the law, the torso design (None for a design
    without torso) and the start (q0, dq0, stance) of the active biped."""

    gait: Gait
    law: UvgLaw
    torso: TorsoAnalysis | None
    initial: tuple

    def controller(self, period: float = 0.001) -> UvgController:
        """The law as a controller with zero-order hold ``period`` (s); the simulator
        evaluates it in its compiled code."""
        return CompiledUvgController(self.law, period)


def uvg_setup(active: BipedModel, gait: Gait,
              settings: UvgSettings | None = None) -> UvgSetup:
    """UVG for ``active`` at a* = ``gait.slope`` (``gait``: the passive gait of
    ``gait.passive.passive_model(active.params)``) with ``settings`` (default: the
    paper's law, no torso damping); the start puts the torso at rest at its stable
    equilibrium. Raises TorsoCannotBalance for a torso too weak."""
    law = UvgLaw(gait.model, gait.slope, settings)
    torso = analyze_torso(active.params, law, gait) if active.has_torso else None
    start = initial_state(gait, torso.theta_stable if torso is not None else None)
    return UvgSetup(gait, law, torso, start)


def uvg_limit_cycle(active: BipedModel, setup: UvgSetup) -> Gait:
    """The controlled biped's own period-one gait on level ground under UVG (torso
    included), by Newton on the closed-loop step map from ``setup``'s start. Its
    eigenvalues are the closed loop's."""
    q0, dq0, _ = setup.initial
    z0 = active.reduced_from_state(q0, dq0)
    config = replace(MAP_CONFIG, rtol=1e-10, atol=1e-11)  # the 1 kHz hold costs time
    return find_gait(active, 0.0, z0, controller=setup.controller(), config=config,
                     tol=1e-8)


def replication_error_deg(traj: Trajectory, gait: Gait, samples: int = 50) -> float:
    """Max |joint angle difference| (deg) over the step phase between the last whole
    step of ``traj`` and one step of the passive ``gait``, legs relabelled to
    stance/swing."""
    passive = passive_step(gait)
    t_start, t_end = traj.steps[-2].time, traj.steps[-1].time
    stance = traj.steps[-2].new_stance
    mask = (traj.t >= t_start) & (traj.t < t_end)
    phase = np.linspace(0, 1, samples, endpoint=False)

    def legs(t, q, st, t0, t1):
        a = q[:, LEG_COLUMNS]
        if st == 2:
            a = relabel.motors(a)
        s = (t - t0) / (t1 - t0)
        return np.column_stack([np.interp(phase, s, a[:, i]) for i in range(4)])

    walked = legs(traj.t[mask], traj.q[mask], stance, t_start, t_end)
    pm = passive.t < passive.steps[0].time
    slope_gait = legs(passive.t[pm], passive.q[pm], 1, passive.t[0], passive.steps[0].time)
    return float(np.degrees(np.max(np.abs(walked - slope_gait))))


# ------------------------------------------------------------------ the gait cache
#: Bumped when what a cached gait means changes (map settings, integrator, fields).
GAIT_CACHE_VERSION = 1


def verified_passive_gait(reference: BipedModel, slope: float) -> Gait:
    """The passive gait of ``reference`` (``gait.passive.passive_model``) on ``slope``
    (rad): read from the design cache when this design (its fingerprint), slope and
    step-map settings were solved and verified before, else ``find_passive_gait`` (its
    Newton converged: the fixed point maps to itself) and stored. A warm start reads
    one small JSON file instead of re-solving the fixed point."""
    path = cache_dir() / "gaits" / f"{_gait_key(reference, slope)}.json"
    try:
        data = json.loads(path.read_text())
        eigenvalues = np.array(data["eigenvalues_re"]) + 1j * np.array(data["eigenvalues_im"])
        return Gait(data["slope"], np.array(data["z"], float), data["step_length"],
                    data["step_period"], data["speed"], eigenvalues, data["residual"],
                    data["iterations"], data["energy_loss"], model=reference)
    except (OSError, ValueError, KeyError, TypeError):
        pass
    gait = find_passive_gait(reference, slope)
    record = {"slope": gait.slope, "z": [float(v) for v in gait.z],
              "step_length": gait.step_length, "step_period": gait.step_period,
              "speed": gait.speed, "residual": gait.residual, "iterations": gait.iterations,
              "energy_loss": gait.energy_loss,
              "eigenvalues_re": [float(e.real) for e in np.asarray(gait.eigenvalues)],
              "eigenvalues_im": [float(e.imag) for e in np.asarray(gait.eigenvalues)]}
    write_json_atomic(path, record)
    return gait


def _gait_key(reference: BipedModel, slope: float) -> str:
    text = json.dumps({"design": fingerprint_sha256(model_fingerprint(reference.params)),
                       "slope": round(float(slope), 12), "map": asdict(MAP_CONFIG),
                       "version": GAIT_CACHE_VERSION}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:24]
