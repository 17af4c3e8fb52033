"""Passive gaits: the step-to-step (Poincare) map, its fixed points and their stability.

The Poincare section is "just after heelstrike, leg 1 in stance". A point on it is the
minimal state ``z = [angles, rates]`` (see ``BipedModel``); the map simulates one step,
applies the impact and relabels the legs (W) so that the new stance leg is leg 1 again.
A period-one gait is a fixed point ``P(z*) = z*``, found by Newton's method on
``P(z) - z`` with a finite-difference Jacobian; it is stable when every eigenvalue of
the linearised map ``dP/dz`` lies inside the unit circle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uvg_ros.errors import UvgError
from uvg_ros.model.equations import BipedModel
from uvg_ros.sim.controller import Controller
from uvg_ros.sim.simulator import SimConfig, Simulator, Trajectory

#: Integration tolerances for map evaluations: tight, so that a fixed point maps to
#: itself to ~1e-10 and finite-difference Jacobians are accurate to ~1e-5.
MAP_CONFIG = SimConfig(rtol=1e-11, atol=1e-12)


class GaitNotFound(UvgError):
    """Newton's method did not converge to a gait (message says why). ``failure`` is the
    simulator's failure kind (``sim.events.FAILURES``: fall, scuff, ...) when the step
    map failed there or, for a Newton that stalled, where its last trial step failed;
    None when the map walked and Newton simply did not converge."""

    def __init__(self, message: str, failure: str | None = None):
        super().__init__(message)
        self.failure = failure


@dataclass
class StepOutcome:
    """One application of the step map from a section point."""

    z_next: np.ndarray | None      # relabelled post-impact state, None on failure
    failure: str | None
    step_length: float = math.nan  # m
    step_period: float = math.nan  # s
    hip_advance: float = math.nan  # m, hip x displacement over the step
    energy_loss: float = math.nan  # J
    trajectory: Trajectory | None = None


@dataclass
class Gait:
    """A period-one gait of ``model`` on slope ``slope`` (rad)."""

    slope: float
    z: np.ndarray
    step_length: float
    step_period: float
    speed: float
    eigenvalues: np.ndarray
    residual: float
    iterations: int
    energy_loss: float = math.nan
    model: BipedModel = field(kw_only=True, repr=False)

    @property
    def stable(self) -> bool:
        return bool(np.max(np.abs(self.eigenvalues)) < 1.0)

    def summary(self) -> dict:
        return {
            "found": True,
            "slope_deg": math.degrees(self.slope),
            "step_length_m": self.step_length,
            "step_period_s": self.step_period,
            "speed_mps": self.speed,
            "eigenvalues_abs": sorted((float(abs(e)) for e in self.eigenvalues), reverse=True),
            "stable": self.stable,
            "fixed_point_residual": self.residual,
            "newton_iterations": self.iterations,
            "impact_energy_loss_j": self.energy_loss,
            "state": self.z.tolist(),
        }


def step_map(model: BipedModel, slope: float, z: np.ndarray,
             controller: Controller | None = None, config: SimConfig = MAP_CONFIG,
             keep_trajectory=False) -> StepOutcome:
    """Simulate one step from section point ``z`` (leg 1 in stance); ``controller``
    None: passive."""
    q, dq = model.state_from_reduced(np.asarray(z, float), 1)
    traj = Simulator(model, slope, controller, config).run(q, dq, 1, steps=1)
    if traj.failure is not None and not traj.steps:
        return StepOutcome(None, f"{traj.failure.kind}: {traj.failure.detail}",
                           trajectory=traj if keep_trajectory else None)
    event = traj.steps[0]
    assert traj.final is not None  # the simulator records the state after each event
    _, q1, dq1, _, _ = traj.final
    z_next = model.reduced_from_state(model.W @ q1, model.W @ dq1)
    failure = f"{traj.failure.kind}: {traj.failure.detail}" if traj.failure else None
    return StepOutcome(z_next, failure, event.step_length, event.step_period,
                       float(q1[0] - q[0]), event.energy_loss,
                       traj if keep_trajectory else None)


def passive_step(gait: Gait) -> Trajectory:
    """One step of ``gait`` on its model and slope, from its section state (leg 1 in
    stance) to the heelstrike and a sample past it."""
    out = step_map(gait.model, gait.slope, gait.z, keep_trajectory=True)
    if out.failure or out.trajectory is None:
        raise GaitNotFound(f"the gait's own step fails ({out.failure})")
    return out.trajectory


def _map_or_raise(model, slope, z, controller, config):
    out = step_map(model, slope, z, controller, config)
    if out.z_next is None or out.failure:
        raise GaitNotFound(f"the step map fails from this state ({out.failure})",
                           _kind(out.failure))
    return out


def _kind(failure: str | None) -> str | None:
    """The failure kind of a StepOutcome's ``failure`` text ('kind: detail')."""
    return failure.split(":", 1)[0] if failure else None


def map_jacobian(model, slope, z, controller=None, config=MAP_CONFIG, eps=1e-6,
                 base=None) -> np.ndarray:
    """Forward-difference Jacobian dP/dz on the section's degrees of freedom."""
    mask = model.section_mask
    base = base if base is not None else _map_or_raise(model, slope, z, controller, config).z_next
    cols = np.flatnonzero(mask)
    jac = np.zeros((len(cols), len(cols)))
    for j, i in enumerate(cols):
        dz = np.zeros(len(z))
        dz[i] = eps
        moved = _map_or_raise(model, slope, z + dz, controller, config).z_next
        jac[:, j] = (moved - base)[mask] / eps
    return jac


def find_gait(model: BipedModel, slope: float, z_guess, controller: Controller | None = None,
              config: SimConfig = MAP_CONFIG, tol: float = 1e-9,
              max_iter: int = 25) -> Gait:
    """Newton's method for the fixed point of the step map on ``slope`` (rad).

    Raises ``GaitNotFound`` when the map fails or Newton does not converge.
    """
    mask = model.section_mask
    z = np.where(mask, np.asarray(z_guess, dtype=float), 0.0)
    out = _map_or_raise(model, slope, z, controller, config)
    residual = float(np.max(np.abs(out.z_next - z)))
    eye = np.eye(int(mask.sum()))
    for iteration in range(1, max_iter + 1):
        jac = map_jacobian(model, slope, z, controller, config, base=out.z_next)
        step = np.zeros(len(z))
        step[mask] = np.linalg.lstsq(jac - eye, -(out.z_next - z)[mask], rcond=None)[0]
        # Damped Newton: halve the step until the residual decreases.
        trial_failure = None
        for _ in range(8):
            try:
                trial = _map_or_raise(model, slope, z + step, controller, config)
                trial_res = float(np.max(np.abs(trial.z_next - (z + step))))
            except GaitNotFound as err:
                trial_res, trial_failure = math.inf, err.failure
            if trial_res < residual:
                break
            step *= 0.5
        else:
            if residual < tol:
                # a guess that already is the fixed point: no step can improve on the
                # rounding floor, and none is needed
                return Gait(slope, z, out.step_length, out.step_period,
                            out.hip_advance / out.step_period, np.linalg.eigvals(jac),
                            residual, iteration - 1, out.energy_loss, model=model)
            where = f"; the map fails at its trial steps ({trial_failure})" \
                if trial_failure else ""
            raise GaitNotFound(f"Newton stalled at residual {residual:.2e} "
                               f"after {iteration} iterations{where}", trial_failure)
        z, out, residual = z + step, trial, trial_res
        if residual < tol:
            jac = map_jacobian(model, slope, z, controller, config, base=out.z_next)
            return Gait(slope, z, out.step_length, out.step_period,
                        out.hip_advance / out.step_period, np.linalg.eigvals(jac), residual,
                        iteration, out.energy_loss, model=model)
    raise GaitNotFound(f"Newton did not converge in {max_iter} iterations "
                       f"(residual {residual:.2e})")


def settle(model, slope, z, steps=30, controller=None, config: SimConfig | None = None):
    """Iterate the step map (a walker left to itself); returns the last section state
    and the history of step-to-step changes, or raises on failure."""
    config = config or SimConfig()
    changes = []
    for _ in range(steps):
        out = step_map(model, slope, z, controller, config)
        if out.z_next is None or out.failure:
            raise GaitNotFound(f"the walker failed while settling ({out.failure})",
                               _kind(out.failure))
        changes.append(float(np.max(np.abs(out.z_next - z))))
        z = out.z_next
    return z, changes


def scan_slopes(model, slopes_rad, z_start, **kw):
    """Continue a gait along ``slopes_rad`` (ordered), each seeded by its neighbour.

    Returns a list of (slope, Gait or None, message)."""
    results, z = [], np.asarray(z_start, float)
    for slope in slopes_rad:
        try:
            gait = find_gait(model, slope, z, **kw)
            results.append((slope, gait, ""))
            z = gait.z
        except GaitNotFound as err:
            results.append((slope, None, str(err)))
    return results
