"""The simulator node's core, without ROS: control-period stepping, command checks,
torque limits and run-end bookkeeping around ``Simulator``'s stepping API.

``SimSession`` does exactly what ``Simulator.run`` does for a controller with a period
(state -> torques -> ``advance(period, torques, max_steps=remaining)``), one control
period per call, so a lockstep run in the ROS graph and :func:`reference_run` in one
process make the same calls with the same numbers and give the same trajectory.
:func:`reference_run` feeds a ``Monitor`` (the COT stream of ``uvg_ros.metrics``, which
the caller builds: the simulator does not compute metrics) what the graph's COT monitor
receives, with the same stamps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from uvg_ros.errors import UvgError
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.finite import all_finite
from uvg_ros.model.names import HIP_X, MOTOR_NAMES
from uvg_ros.sim.controller import Controller, State
from uvg_ros.sim.simulator import SimConfig, Simulator, StepEvent

#: SimStatus values this module produces (see uvg_ros_msgs/SimStatus).
RUNNING, DONE, CONTROLLER_TIMEOUT, INTERRUPTED = ("running", "done", "controller_timeout",
                                                  "interrupted")


class CommandRejected(UvgError):
    """An effort command that must not be applied; the message says why."""


def check_command(names, efforts, expected=MOTOR_NAMES) -> np.ndarray:
    """Motor torques (4,) in ``expected`` order from a command's ``name``/``effort``
    lists, or CommandRejected (wrong length, unknown/duplicate/missing names,
    non-finite values)."""
    if len(efforts) == len(expected) and tuple(names) == tuple(expected):
        tau = np.array(efforts, dtype=float)  # the usual case (names in order): fast
    else:
        names, efforts = list(names), list(efforts)
        if len(names) != len(expected) or len(efforts) != len(expected):
            raise CommandRejected(f"need {len(expected)} names and efforts "
                                  f"(got {len(names)} names, {len(efforts)} efforts)")
        if sorted(names) != sorted(expected):
            raise CommandRejected(f"joint names {names} are not {list(expected)}")
        by_name = dict(zip(names, efforts, strict=True))
        tau = np.array([float(by_name[n]) for n in expected])
    if not all_finite(tau):
        raise CommandRejected(f"non-finite effort in {tau.tolist()}")
    return tau


@dataclass
class Counters:
    """What the simulator counts over a run (SimStatus and logs)."""

    states_published: int = 0    # biped states sent to the controller
    commands_applied: int = 0    # commands that set the held torques
    rejected: int = 0            # commands refused (names, lengths, non-finite)
    duplicates: int = 0          # second answers to a re-sent state (dropped)
    clamped: int = 0             # commands cut to the torque limit
    missed_deadlines: int = 0    # realtime: ticks reached before their command (torque held)
    resends: int = 0             # states sent again when no answer came in time
    overruns: int = 0            # realtime: control periods skipped (a tick came late)

    def detail(self) -> str:
        return (f"states={self.states_published} applied={self.commands_applied} "
                f"clamped={self.clamped} duplicates={self.duplicates} resends={self.resends} "
                f"overruns={self.overruns}")


@dataclass
class SimSession:
    """One run: ``state`` -> ``apply(torques)`` -> ... until ``finished``.

    ``steps`` heelstrikes (0 = no limit), ``max_time`` s of simulated time (0 = none),
    ``limits`` (4,) N m per motor.
    """

    model: BipedModel
    slope: float
    period: float
    q0: np.ndarray
    dq0: np.ndarray
    stance: int
    steps: int = 10
    max_time: float = 0.0
    limits: np.ndarray = field(default_factory=lambda: np.full(4, np.inf))
    config: SimConfig | None = None
    counters: Counters = field(default_factory=Counters)

    def __post_init__(self):
        self.sim = Simulator(self.model, self.slope, None, self.config, record=False)
        # Build (or load) the generated code now, not inside the first control period
        # or at the first heelstrike.
        self.sim.compiled_integrator()
        self.model.fast_kinematics  # noqa: B018 (a cached property: built here)
        self.sim.reset(np.asarray(self.q0, float), np.asarray(self.dq0, float), self.stance)
        self.limits = np.asarray(self.limits, float)
        self.held = np.zeros(4)      # torques held over the last period (N m)
        self.status = RUNNING
        self.detail = ""
        self.t0 = self.sim.t
        self._check_end()

    # ------------------------------------------------------------------ stepping
    @property
    def state(self) -> State:
        return self.sim.state

    @property
    def steps_completed(self) -> int:
        return len(self.sim.steps)

    @property
    def finished(self) -> bool:
        return self.status != RUNNING

    def clamp(self, tau) -> np.ndarray:
        """Torques within the limits; counts a clamped command."""
        tau = np.asarray(tau, float)
        if (np.abs(tau) <= self.limits).all():  # the usual case: nothing to clip
            return tau
        out = np.minimum(np.maximum(tau, -self.limits), self.limits)  # np.clip: 2x slower
        if (out != tau).any():
            self.counters.clamped += 1
        return out

    def apply(self, tau) -> list[StepEvent]:
        """Hold ``tau`` (already checked and clamped) for one control period."""
        if self.finished:
            raise RuntimeError("the run has ended")
        remaining = None if self.steps == 0 else self.steps - self.steps_completed
        self.held = np.asarray(tau, float)
        self.counters.commands_applied += 1
        events = self.sim.advance(self.period, self.held, max_steps=remaining)
        self._check_end()
        return events

    def end(self, status: str, detail: str = ""):
        """End the run from outside (controller timeout, interrupt)."""
        if not self.finished:
            self.status, self.detail = status, detail

    def _check_end(self):
        sim = self.sim
        if sim.failure is not None:
            f = sim.failure
            self.status = f.kind
            self.detail = f"{f.kind} at step {f.step} (t={f.time:.4f} s): {f.detail}"
        elif self.steps and self.steps_completed >= self.steps:
            self.status, self.detail = DONE, f"{self.steps_completed} steps"
        elif self.max_time and sim.t >= self.t0 + self.max_time - 1e-12:
            self.status, self.detail = DONE, f"max_time {self.max_time:g} s reached"

    # ------------------------------------------------------------------ summaries
    def generalised_effort(self) -> np.ndarray:
        """B tau of the torques held over the last period (n,)."""
        return self.model.actuation @ self.held

    def speed(self) -> float:
        """Mean speed over the completed steps (m/s): (hip x at the last heelstrike -
        start) / the sum of their periods; nan before the first."""
        steps = self.sim.steps
        if not steps:
            return math.nan
        duration = sum(s.step_period for s in steps)
        return (steps[-1].hip_x - float(self.q0[HIP_X])) / duration


class Monitor(Protocol):
    """What the graph's COT monitor receives, in order, keyed by message stamps (integer
    ns): joint states, effort commands, heelstrike events (``CotStream`` is one)."""

    def add_state(self, stamp: int, dq, hip_x: float, stance: int): ...

    def add_effort(self, stamp: int, tau): ...

    def add_heelstrike(self, stamp: int, step_index: int, hip_x: float,
                       step_period: float): ...

    def flush(self): ...


@dataclass(frozen=True)
class ReferenceRun:
    """How an in-process run ended: ``status`` (a SimStatus value: done or a failure
    kind), its ``detail``, heelstrikes ``steps``, mean ``speed`` (m/s), end time (s)."""

    status: str
    detail: str
    steps: int
    speed: float
    time: float


def reference_run(session: SimSession, controller: Controller,
                  monitor: Monitor | None = None) -> ReferenceRun:
    """Drive ``session`` in-process with ``controller.torques(state)``, exactly as the
    lockstep graph does, feeding ``monitor`` the samples the graph's COT monitor gets."""
    monitor = _Unmonitored() if monitor is None else monitor
    while not session.finished:
        state = session.state
        key = stamp_ns(state.t)
        monitor.add_state(key, state.dq, state.q[HIP_X], state.stance)
        tau = session.clamp(np.asarray(controller.torques(state), float))
        monitor.add_effort(key, tau)
        for ev in session.apply(tau):
            monitor.add_heelstrike(stamp_ns(ev.time), ev.step - 1, ev.hip_x, ev.step_period)
    final = session.state
    monitor.add_state(stamp_ns(final.t), final.dq, final.q[HIP_X], final.stance)
    monitor.flush()
    return ReferenceRun(session.status, session.detail, session.steps_completed,
                        session.speed(), final.t)


class _Unmonitored:
    """A Monitor that ignores everything."""

    def add_state(self, stamp, dq, hip_x, stance):
        pass

    def add_effort(self, stamp, tau):
        pass

    def add_heelstrike(self, stamp, step_index, hip_x, step_period):
        pass

    def flush(self):
        pass


def stamp_ns(t: float) -> int:
    """Simulation time (s) as the integer nanoseconds of a message stamp."""
    return int(round(t * 1e9))
