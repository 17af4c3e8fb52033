"""Speed commands under UVG: a walk whose virtual slope a* changes at heelstrikes.

A command schedule is a list of (at, speed): ``at`` in simulated seconds or in steps
(``clock``), ``speed`` in m/s. Each command maps to a* through the design's speed table
(``gait.speed_table``); a speed outside the stable band is refused with its reason and
the walk keeps its current a*. A command takes effect at the first heelstrike at or
after its time: the law is a function of q on a fixed a*, and a heelstrike is where the
passive gaits of two slopes are closest to each other (both start from the section).
The change is either direct or ramped linearly in a* over ``ramp_steps`` steps.

The walk is simulated one step at a time, each step under the law of its a*, from the
previous step's final state (the simulator's own heelstrike map in between).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uvg_ros import progress
from uvg_ros.control.modes import SETTLE_TOLERANCE, Refusal, WalkRequest
from uvg_ros.control.uvg import CompiledUvgController, UvgLaw, UvgSettings
from uvg_ros.errors import UvgError
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.speed_table import SpeedTable
from uvg_ros.gait.walk import uvg_limit_cycle, uvg_setup, verified_passive_gait
from uvg_ros.model.equations import BipedModel
from uvg_ros.sim.simulator import SimConfig, Simulator
from uvg_ros.sim.trajectory import Failure

#: ``clock`` values of a schedule.
CLOCKS = ("time", "step")
#: deg per step: the default ramp rate of a*. Measured over the 20 changes between 5
#: speeds across config/biped.yaml's band (benchmarks/speed_changes.py): at 0.25 none
#: falls (mean 11.1 steps to settle, worst 19); at 0.5 six do, a direct change 12 and a
#: fixed 5-step ramp 3 (the changes from the band's fast end scuff: the swing leg,
#: slowed at once, lands short).
RAMP_DEG_PER_STEP = 0.25


@dataclass
class StepRecord:
    """One step of a commanded walk: its number (1 = the first heelstrike), the
    heelstrike time (s), the a* it was walked on (rad), the commanded speed then (m/s)
    and the hip's mean speed over it (m/s)."""

    step: int
    time: float
    a_star: float
    commanded: float
    speed: float


@dataclass
class CommandedWalk:
    """Steps walked, commands refused, and how the walk ended (``failure`` None: it
    walked every step asked)."""

    steps: list[StepRecord] = field(default_factory=list)
    refused: list[Refusal] = field(default_factory=list)
    failure: Failure | None = None
    final: tuple | None = None  # (q, dq, stance, t, x0) after the last step


class LawBank:
    """UVG laws by a*, made once each (a law compiles its expressions): a ramp revisits
    the same a* values across changes."""

    def __init__(self, active: BipedModel, settings: UvgSettings | None = None,
                 period: float = 0.001):
        self.reference = passive_model(active.params)
        self.settings = settings or UvgSettings()
        self.period = period
        self._laws: dict[float, CompiledUvgController] = {}

    @staticmethod
    def key(a_star: float) -> float:
        return round(float(a_star), 12)

    def built(self, a_star: float) -> CompiledUvgController | None:
        """The law of ``a_star`` if it is made already, else None (nothing is built)."""
        return self._laws.get(self.key(a_star))

    def controller(self, a_star: float) -> CompiledUvgController:
        key = self.key(a_star)
        if key not in self._laws:
            self._laws[key] = CompiledUvgController(
                UvgLaw(self.reference, key, self.settings), self.period)
        return self._laws[key]


def ramp(a_from: float, a_to: float, ramp_steps: int) -> list[float]:
    """The a* of the ``ramp_steps`` steps that lead from ``a_from`` to ``a_to`` (the
    last is ``a_to``); one step is a direct change. The values are rounded to 1e-4 deg
    so that ramps between the same commands reuse their laws."""
    if ramp_steps < 1:
        raise UvgError(f"ramp_steps must be >= 1 (got {ramp_steps})")
    fractions = np.arange(1, ramp_steps + 1) / ramp_steps
    return [math.radians(round(math.degrees(a_from + f * (a_to - a_from)), 4))
            for f in fractions]


def ramp_length(a_from: float, a_to: float, ramp_steps: int,
                max_step_deg: float | None) -> int:
    """Steps of the ramp from ``a_from`` to ``a_to`` (rad): ``ramp_steps``, or with
    ``max_step_deg`` (deg per step) as many as that rate needs (at least one)."""
    if max_step_deg is None:
        return ramp_steps
    if not max_step_deg > 0:
        raise UvgError(f"max_step_deg must be > 0 (got {max_step_deg!r})")
    change = abs(math.degrees(a_to - a_from))
    return max(1, math.ceil(change / max_step_deg - 1e-9))


def commanded_walk(active: BipedModel, table: SpeedTable, initial: tuple, a_star0: float,
                   schedule, steps: int, *, clock: str = "time", ramp_steps: int = 1,
                   max_step_deg: float | None = RAMP_DEG_PER_STEP,
                   laws: LawBank | None = None,
                   config: SimConfig | None = None) -> CommandedWalk:
    """``steps`` level steps of ``active`` under UVG from ``initial`` = (q0, dq0, stance),
    walking at a* = ``a_star0`` (rad) until the commands of ``schedule`` [(at, speed
    m/s), ...] (``at`` in s or steps, per ``clock``) change it at heelstrikes, directly
    or over ``ramp_steps`` steps when ``max_step_deg`` is None; with ``max_step_deg``
    (the default) the ramp takes as many steps as a* needs to change by at most that
    much per step. Commands outside the band
    are refused and recorded."""
    if clock not in CLOCKS:
        raise UvgError(f"clock must be one of {CLOCKS} (got {clock!r})")
    if any(speed is None for _, speed in schedule):
        raise UvgError("a stop command needs the stopping mode; this walk changes speed "
                       "only")
    laws = laws or LawBank(active)
    pending = sorted(((float(at), speed) for at, speed in schedule), key=lambda c: c[0])
    out = CommandedWalk()
    q, dq, stance = initial
    t, x0, a_now, plan = 0.0, None, float(a_star0), []
    commanded = table.speed_for(a_now)
    sim = Simulator(active, 0.0, None, config or SimConfig(), record=False)
    with progress.bar("commanded walk", total=steps, unit="steps") as shown:
        for step in range(1, steps + 1):
            now = t if clock == "time" else step - 1
            while pending and pending[0][0] <= now + 1e-12:
                at, speed = pending.pop(0)
                try:
                    target = table.a_star_for(speed)
                except UvgError as err:
                    out.refused.append(Refusal(at, WalkRequest(at, speed), str(err)))
                    continue
                commanded = float(speed)
                plan = ramp(a_now, target, ramp_length(a_now, target, ramp_steps, max_step_deg))
            if plan:
                a_now = plan.pop(0)
            sim.controller = laws.controller(a_now)
            traj = sim.run(q, dq, stance, 1, t0=t, x0=x0)
            if traj.failure is not None:
                out.failure = traj.failure
                break
            event = traj.steps[0]
            hip_start = q[0]
            final = traj.final
            assert final is not None  # Simulator.trajectory() always sets it
            q, dq, stance, x0 = final.q, final.dq, final.stance, final.x0
            out.steps.append(StepRecord(step, event.time, a_now, commanded,
                                        (event.hip_x - hip_start) / event.step_period))
            t = event.time
            shown.advance(detail=f"{t:.2f} s, a* {math.degrees(a_now):.3f} deg")
    out.final = (q, dq, stance, t, x0)
    return out


@dataclass(frozen=True)
class Cycle:
    """UVG's level-ground limit cycle at ``a_star`` (rad): its start (q0, dq0, stance)
    just after a heelstrike, its speed (m/s) and its step period (s)."""

    a_star: float
    initial: tuple
    speed: float
    period: float


def uvg_cycle(active: BipedModel, a_star: float, settings: UvgSettings | None = None) -> Cycle:
    """The closed loop's own period-one gait at ``a_star`` (``walk.uvg_limit_cycle``)."""
    reference = passive_model(active.params)
    setup = uvg_setup(active, verified_passive_gait(reference, a_star), settings)
    gait = uvg_limit_cycle(active, setup)
    q, dq = active.state_from_reduced(gait.z, 1)
    return Cycle(float(a_star), (q, dq, 1), float(gait.speed), float(gait.step_period))


def steps_to_settle(speeds, target: float, tolerance: float = SETTLE_TOLERANCE) -> int | None:
    """How many steps of ``speeds`` (m/s per step, from the change on) pass before every
    later step is within ``tolerance`` of ``target``: 0 when the first already is; None
    when the last step is still outside (not settled within the walk)."""
    speeds = np.asarray(speeds, float)
    outside = np.flatnonzero(np.abs(speeds - target) > tolerance * abs(target))
    if outside.size == 0:
        return 0
    last = int(outside[-1])
    return None if last == len(speeds) - 1 else last + 1


@dataclass(frozen=True)
class SpeedChange:
    """One change of a grid: from ``v_from`` to ``v_to`` (commanded, m/s), the new
    cycle's own speed (m/s), the steps to settle within 1 % of it (None: not within the
    walk) and the failure kind if the walk fell."""

    v_from: float
    v_to: float
    ramp_steps: int | str
    cycle_speed: float
    settle_steps: int | None
    failure: str | None


def speed_change_grid(active: BipedModel, table: SpeedTable, speeds, ramp_steps: int = 1,
                      steps_after: int = 40, settings: UvgSettings | None = None,
                      laws: LawBank | None = None, pairs=None,
                      max_step_deg: float | None = RAMP_DEG_PER_STEP) -> list[SpeedChange]:
    """Every ordered pair of ``speeds`` (m/s; or the given ``pairs``): start on UVG's
    cycle at the first speed, command the second at the first heelstrike, walk
    ``steps_after`` steps and count the steps to settle (``steps_to_settle``). The ramp:
    ``max_step_deg`` per step, or ``ramp_steps`` steps when it is None."""
    laws = laws or LawBank(active, settings)
    cycles = {v: uvg_cycle(active, table.a_star_for(v), laws.settings) for v in speeds}
    if pairs is None:
        pairs = [(a, b) for a in speeds for b in speeds if a != b]
    rows = []
    for v_from, v_to in pairs:
        start, new = cycles[v_from], cycles[v_to]
        walked = commanded_walk(active, table, start.initial, start.a_star, [(0, v_to)],
                                steps_after, clock="step", ramp_steps=ramp_steps,
                                max_step_deg=max_step_deg, laws=laws)
        settle = None if walked.failure else steps_to_settle(
            [s.speed for s in walked.steps], new.speed)
        how = ramp_steps if max_step_deg is None else f"<= {max_step_deg:g} deg/step"
        rows.append(SpeedChange(v_from, v_to, how, new.speed, settle,
                                walked.failure.kind if walked.failure else None))
    return rows
