"""biped_sim's run from rest, without ROS: ``SimSession``'s stepping around the library's
double-support simulator (``sim.support.SupportSimulator``).

The run starts standing in static double support at the initiation plan's rest
posture (``optim.transient.TransientPlan.rest_state``), both feet on the ground. Each
control period holds the command's torques through whatever contact changes the
physics makes: a lift-off (a foot's normal force reaches zero: single stance on the
other), a heelstrike (the simulator's impact) or a touchdown (a landing whose trailing
foot stays: both feet held, double support again). Heelstrikes and touchdowns complete
steps and come out as ``StepEvent``s, numbered from 1 over the run, with the step's
period (from the previous heelstrike, or the lift-off that began the first step) and
length (between the feet's contact points at the landing). The run ends at ``steps``
heelstrikes or ``max_time`` (0: none), at a failure, or from outside (``end``: the
mode manager's "at rest", a controller timeout, a signal).

The contact rules of a robot meant to stand are the library's walk from rest's
(``gait.from_rest``), keyed by the mode the mode manager announces (``mode``): while
standing or stopping a foot that leaves an impact slower than ``RESTING_LIFT`` stays
down (a touchdown), and when the stopping plan's step is over without a landing, a
swing foot within ``LANDING_GAP`` of the ground is put down; knee buckling is watched at
the stopping step's planned crouch (``optim.transient.REST_BUCKLE_DEG``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from uvg_ros.control.modes import STANDING, STOPPING
from uvg_ros.gait.from_rest import LANDING_GAP, RESTING_LIFT
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import HIP_X
from uvg_ros.optim.transient import REST_BUCKLE_DEG
from uvg_ros.sim.controller import State
from uvg_ros.sim.session import DONE, RUNNING, Counters
from uvg_ros.sim.simulator import SimConfig
from uvg_ros.sim.support import SupportSimulator
from uvg_ros.sim.trajectory import StepEvent

#: ``SupportEvent`` kinds that complete a step.
LANDINGS = ("heelstrike", "touchdown")


@dataclass
class SupportSession:
    """``SimSession``'s interface (state, clamp, apply, end, status, counters) over a
    ``SupportSimulator`` that starts standing at ``q_stand``."""

    model: BipedModel
    period: float
    q_stand: np.ndarray
    steps: int = 0
    max_time: float = 0.0
    limits: np.ndarray = field(default_factory=lambda: np.full(4, np.inf))
    config: SimConfig | None = None
    counters: Counters = field(default_factory=Counters)
    stopping_period: float = math.inf  # s: the stopping plan's step

    def __post_init__(self):
        self.support = SupportSimulator(self.model, replace(self.config or SimConfig(),
                                                            buckle_deg=REST_BUCKLE_DEG))
        self.resting = True                # standing or stopping: resting contacts
        self.touch_down_at: float | None = None  # stopping: when its step is over
        self.support.sim.compiled_integrator()  # built now, not in the first period
        self.model.fast_kinematics  # noqa: B018 (a cached property: built here)
        self.support.stand(np.asarray(self.q_stand, float))
        self.limits = np.asarray(self.limits, float)
        self.held = np.zeros(4)
        self.status, self.detail = RUNNING, ""
        self.t0 = self.support.t
        self.completed: list[StepEvent] = []
        self._step_start = self.t0       # the current step's start (lift-off or landing)
        self._strike_x = self._feet_x()[self._front()]
        self._check_end()

    # ------------------------------------------------------------------ SimSession's
    @property
    def sim(self):
        """What biped_sim reads of the simulator (``stance``)."""
        return self.support

    @property
    def state(self) -> State:
        return self.support.state

    @property
    def steps_completed(self) -> int:
        return len(self.completed)

    @property
    def finished(self) -> bool:
        return self.status != RUNNING

    @property
    def double_support(self) -> bool:
        return self.support.double_support

    def clamp(self, tau) -> np.ndarray:
        tau = np.asarray(tau, float)
        out = np.minimum(np.maximum(tau, -self.limits), self.limits)
        if (out != tau).any():
            self.counters.clamped += 1
        return out

    def apply(self, tau) -> list[StepEvent]:
        """Hold ``tau`` (checked and clamped) for one control period; the steps it
        completed."""
        if self.finished:
            raise RuntimeError("the run has ended")
        self.held = np.asarray(tau, float)
        self.counters.commands_applied += 1
        support = self.support
        if self.resting:
            events = support.hold(self.period, _Held(self.held, self.period),
                                  resting_lift=RESTING_LIFT)
        else:
            events = support.advance(self.period, self.held)
        if self.touch_down_at is not None and support.t >= self.touch_down_at - 1e-12:
            self.touch_down_at = None  # once, as the library's stopping step
            touched = support.touch_down(LANDING_GAP) if not events else None
            events = events + ([touched] if touched is not None else [])
        out = []
        for event in events:
            if event.kind == "liftoff":
                self._step_start = event.time
                continue
            feet = self._feet_x()
            landed = feet[self._front()]
            step = StepEvent(len(self.completed) + 1, event.time, event.hip_x,
                             landed - self._strike_x, event.time - self._step_start,
                             math.nan, self.support.stance)
            self._strike_x, self._step_start = landed, event.time
            self.completed.append(step)
            out.append(step)
        self._check_end()
        return out

    def end(self, status: str, detail: str = ""):
        if not self.finished:
            self.status, self.detail = status, detail

    def mode(self, mode: str, time_s: float):
        """The mode manager's mode from ``time_s`` on (its /mode_change)."""
        self.resting = mode in (STANDING, STOPPING)
        self.touch_down_at = time_s + self.stopping_period if mode == STOPPING else None

    # ------------------------------------------------------------------ internals
    def _front(self) -> int:
        return self.support.stance - 1

    def _feet_x(self) -> tuple[float, float]:
        q = self.support.state.q
        return tuple(float(np.asarray(self.model.foot_point[leg](q)).ravel()[0])
                     for leg in (1, 2))

    def _check_end(self):
        support = self.support
        if support.failure is not None:
            f = support.failure
            self.status = f.kind
            self.detail = f"{f.kind} at step {f.step} (t={f.time:.4f} s): {f.detail}"
        elif self.steps and self.steps_completed >= self.steps:
            self.status, self.detail = DONE, f"{self.steps_completed} steps"
        elif self.max_time and support.t >= self.t0 + self.max_time - 1e-12:
            self.status, self.detail = DONE, f"max_time {self.max_time:g} s reached"

    def speed(self) -> float:
        """Mean speed over the completed steps (m/s), nan before the first."""
        if not self.completed:
            return math.nan
        return (self.completed[-1].hip_x - float(self.q_stand[HIP_X])) / \
            (self.completed[-1].time - self.t0)


class _Held:
    """Torques held constant, as a controller of period ``period`` (``hold``'s)."""

    def __init__(self, tau, period: float):
        self.tau, self.period = tau, period

    def torques(self, state: State) -> np.ndarray:
        return self.tau


def standing_session(model: BipedModel, values: dict, plan_file, stopping_file,
                     config) -> SupportSession:
    """biped_sim's session of a run from rest: standing at the rest posture of the
    initiation plan in ``plan_file`` (the stopping plan's step period from
    ``stopping_file``), with biped_sim's parameter ``values``."""
    from uvg_ros.optim import transient

    q_stand, _ = transient.load(plan_file, model).rest_state(model)
    return SupportSession(model, values["control_period"], q_stand, steps=values["steps"],
                          max_time=values["max_time"], limits=np.array(values["torque_limits"]),
                          config=config,
                          stopping_period=transient.load(stopping_file, model).period)
