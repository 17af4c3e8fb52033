"""One robustness trial: a controller on the true design, one disturbance, judged.

The controllers (``CONTROLLERS``):

* ``uvg``: UVG at the a* of the requested speed (``gait.speed_table``), from its own
  level-ground cycle; under model error its law and passive gait are the believed
  design's.
* ``nmpc_effort`` / ``nmpc_cot``: NMPC tracking a TOPT plan of that objective at the
  speed (a trajectory file), from the plan's start; under model error its prediction
  model is the believed design and it takes the plan as made for it.

The trial runs ``SETTLE_STEPS + 1 + AFTER_STEPS`` steps. A push comes during step
``SETTLE_STEPS + 1`` at its phase of the cycle's step period (the walk is on its cycle,
so that step starts at ``SETTLE_STEPS`` periods). The judgement (``judge``): it
survives when no failure comes and the last step's mean speed is within
``SPEED_TOLERANCE`` of the cycle's; ``recover_steps`` counts the steps after the
disturbance before every later one is within it (``gait.commands.steps_to_settle``);
``cot`` is eq. 25 over the steps after the disturbance.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from functools import lru_cache

import numpy as np

from uvg_ros.control.nmpc import NmpcController, NmpcSettings
from uvg_ros.control.robot_io import Motors, MotorSettings, Sensed
from uvg_ros.control.uvg import UvgSettings
from uvg_ros.errors import UvgError
from uvg_ros.gait.commands import steps_to_settle, uvg_cycle
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.poincare import GaitNotFound
from uvg_ros.gait.speed_table import speed_table
from uvg_ros.gait.walk import uvg_setup, verified_passive_gait
from uvg_ros.metrics.cot import trajectory_cot
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.perturb import perturbed
from uvg_ros.optim import trajectory_file
from uvg_ros.optim.verify import initial_full_state
from uvg_ros.robustness.families import (
    AFTER_STEPS,
    SETTLE_STEPS,
    SPEED_TOLERANCE,
    Disturbance,
    disturbance,
)
from uvg_ros.sim.simulator import Simulator
from uvg_ros.sim.terrain import Terrain

CONTROLLERS = ("uvg", "nmpc_effort", "nmpc_cot")
TOTAL_STEPS = SETTLE_STEPS + 1 + AFTER_STEPS


@dataclass(frozen=True)
class TrialSpec:
    controller: str
    speed: float
    family: str
    magnitude: float
    seed: int

    def key(self) -> str:
        return f"{self.controller}|{self.speed:.4f}|{self.family}|{self.magnitude:g}|{self.seed}"


@dataclass(frozen=True)
class TrialResult:
    controller: str
    speed: float
    family: str
    magnitude: float
    seed: int
    survived: bool
    failure: str          # "" when it survived; the failure kind, "off_speed" or "no_controller"
    detail: str
    recover_steps: int | None
    cot: float
    steps: int

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Context:
    """What every trial of a run shares: the design, UVG's settings, NMPC's settings
    and the plans {(objective, speed): trajectory file} the NMPC tracks."""

    params: object
    uvg: UvgSettings = UvgSettings()
    nmpc: NmpcSettings = NmpcSettings()
    plans: tuple = ()  # ((objective, speed, path), ...)

    def plan(self, objective: str, speed: float) -> str:
        path = plan_for(self.plans, objective, speed)
        if path is None:
            raise UvgError(f"no TOPT({objective}) plan at {speed:g} m/s for NMPC")
        return path


def plan_for(plans, objective: str, speed: float) -> str | None:
    """The file of ``plans`` ((objective, speed m/s, path), ...) for ``objective`` at
    ``speed``, or None."""
    return next((path for obj, v, path in plans
                 if obj == objective and abs(v - speed) < 1e-9), None)


@lru_cache(maxsize=8)
def _truth(params) -> BipedModel:
    return BipedModel(params)


@lru_cache(maxsize=16)
def _uvg_start(params, uvg: UvgSettings, speed: float):
    """(a*, cycle start, cycle speed, step period) of UVG at ``speed`` on the true
    design: its own limit cycle's (``gait.commands.uvg_cycle``)."""
    a_star = speed_table(_truth(params), uvg).a_star_for(speed)
    cycle = uvg_cycle(_truth(params), a_star, uvg)
    return a_star, cycle.initial, cycle.speed, cycle.period


def _controller(spec: TrialSpec, ctx: Context, dist: Disturbance):
    """(controller, start state, cycle speed, step period, slope) of the spec,
    believing the disturbed design when there is model error."""
    believed = perturbed(ctx.params, dict(dist.model_factors)) if dist.model_factors \
        else ctx.params
    if spec.controller == "uvg":
        a_star, start, speed, period = _uvg_start(ctx.params, ctx.uvg, spec.speed)
        model = _truth(believed) if believed is ctx.params else BipedModel(believed)
        gait = verified_passive_gait(passive_model(believed), a_star)
        return uvg_setup(model, gait, ctx.uvg).controller(), start, speed, period, 0.0
    objective = spec.controller.removeprefix("nmpc_")
    ref = trajectory_file.load(ctx.plan(objective, spec.speed), ctx.params)
    start = initial_full_state(_truth(ctx.params), ref)
    if believed is not ctx.params:
        ref = replace(ref, params=believed)
        model = BipedModel(believed)
    else:
        model = _truth(ctx.params)
    return (NmpcController(model, ref, ctx.nmpc), start, ref.speed, ref.period,
            ref.settings.slope)


@lru_cache(maxsize=16)
def nominal_peak(spec_controller: str, speed: float, ctx: Context) -> float:
    """The largest |torque| of the controller's undisturbed trial walk (N m)."""
    spec = TrialSpec(spec_controller, speed, "torque_limit", math.inf, 0)
    traj = _walk(spec, ctx, Disturbance())[0]
    return float(np.max(np.abs(traj.tau)))


def _walk(spec: TrialSpec, ctx: Context, dist: Disturbance):
    controller, start, speed, period, slope = _controller(spec, ctx, dist)
    model = _truth(ctx.params)
    q0, dq0, stance = start
    if dist.sensors is not None:
        controller = Sensed(controller, model, dist.sensors, None, stance,
                            model.contact_x0(q0, stance))
    if math.isfinite(dist.torque_fraction) or dist.lag_s > 0:
        limit = dist.torque_fraction * nominal_peak(spec.controller, spec.speed, ctx) \
            if math.isfinite(dist.torque_fraction) else math.inf
        controller = Motors(controller, MotorSettings(limit, dist.lag_s))
    pushes = []
    if any(dist.push):
        pushes = [((SETTLE_STEPS + dist.push_phase) * period, dist.push)]
    terrain = None
    if dist.terrain_mm > 0:
        terrain = Terrain.random(dist.terrain_mm * 1e-3, TOTAL_STEPS + 1, dist.terrain_seed,
                                 speed * period, flat_first=SETTLE_STEPS)
    sim = Simulator(model, slope, controller, terrain=terrain)
    return sim.run(q0, dq0, stance, TOTAL_STEPS, pushes=pushes), speed


def step_speeds(traj) -> np.ndarray:
    """Mean hip speed (m/s) of each completed step."""
    x = [traj.q[0, 0]] + [e.hip_x for e in traj.steps]
    t = [traj.t[0]] + [e.time for e in traj.steps]
    return np.diff(x) / np.diff(t)


def judge(spec: TrialSpec, traj, cycle_speed: float, model) -> TrialResult:
    speeds = step_speeds(traj)
    after = speeds[SETTLE_STEPS:]
    failure, detail = "", ""
    if traj.failure is not None:
        failure, detail = traj.failure.kind, traj.failure.detail
    elif not len(after) or abs(after[-1] - cycle_speed) > SPEED_TOLERANCE * cycle_speed:
        failure = "off_speed"
        detail = (f"last step at {after[-1]:.3f} m/s against the cycle's "
                  f"{cycle_speed:.3f}" if len(after) else "no step after the disturbance")
    survived = failure == ""
    recover = steps_to_settle(after, cycle_speed, SPEED_TOLERANCE) if survived else None
    cot = math.nan
    if survived:
        cot = float(trajectory_cot(model, traj, SETTLE_STEPS, len(traj.steps))["cot"])
    return TrialResult(spec.controller, spec.speed, spec.family, spec.magnitude, spec.seed,
                       survived, failure, detail, recover, cot, len(traj.steps))


def run_trial(spec: TrialSpec, ctx: Context) -> TrialResult:
    """The trial of ``spec`` (a Dask task: importable, its arguments picklable)."""
    dist = disturbance(spec.family, spec.magnitude, spec.seed)
    try:
        traj, speed = _walk(spec, ctx, dist)
    except (GaitNotFound, UvgError) as err:
        # a believed design without a gait at a*, or a controller that cannot be built:
        # the controller cannot walk under this disturbance
        return TrialResult(spec.controller, spec.speed, spec.family, spec.magnitude,
                           spec.seed, False, "no_controller", str(err), None, math.nan, 0)
    return judge(spec, traj, speed, _truth(ctx.params))
