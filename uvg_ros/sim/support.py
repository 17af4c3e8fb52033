"""The hybrid simulator with double support: stand, lift a foot, walk, land on both.

``SupportSimulator`` runs one of two contact phases and passes between them where the
physics does:

* double support (``sim.double_support.DoubleSupport``: both feet rolling, one KKT
  solve for the accelerations and the four contact forces): it ends at ``liftoff``
  when a foot's normal force reaches zero (at once when the torques applied already
  pull it off), and single stance on the other foot begins from the same state (its
  velocities satisfy both constraints, so the one that stays holds);
* single stance (``sim.simulator.Simulator``, untouched: the single-stance paths are
  the simulator's own): a ``heelstrike`` is its plastic impact and the next step.
  When the impact leaves the trailing foot moving into the ground (the simulator's
  ``no_liftoff``), the foot stays: this is a ``touchdown``, the impact with both feet
  held (the M-orthogonal projection of the rates onto both constraints; the
  simulator's single-foot impact is the projection onto one of them, and projections
  onto nested subspaces compose) and double support from there.

Two ways to drive it, as ``Simulator``: ``advance(duration, torques)`` holding torques
(lockstep, a node's control period), or ``hold``/``step`` with a controller (a
``Controller`` evaluated in the integrator: continuously in double support, per its
period in single stance). Everything it ran is recorded in one ``Trajectory`` with a
``contact`` row per sample (0: both feet; 1, 2: that stance leg).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uvg_ros.model.equations import BipedModel
from uvg_ros.model.finite import all_finite
from uvg_ros.model.names import HIP_X, other_leg
from uvg_ros.sim import compiled
from uvg_ros.sim.controller import Controller, State
from uvg_ros.sim.double_support import FALL, LIFTOFF, SLIP, DoubleSupport
from uvg_ros.sim.events import NO_LIFTOFF, NONFINITE, SCUFF
from uvg_ros.sim.simulator import SimConfig, Simulator, _LawHold
from uvg_ros.sim.trajectory import Failure, Trajectory

#: ``SupportEvent.kind`` values.
EVENTS = ("liftoff", "heelstrike", "touchdown")
#: Coulomb friction the feet may use in double support (``gait.standing``'s).
FRICTION = 0.6


@dataclass(frozen=True)
class SupportEvent:
    """A contact change at ``time`` (s): ``kind`` (EVENTS), the stance leg after it (0:
    both feet) and the hip's x (m)."""

    kind: str
    time: float
    stance: int
    hip_x: float


class SupportSimulator:
    """``model`` on level ground in single or double support (module docstring)."""

    def __init__(self, model: BipedModel, config: SimConfig | None = None,
                 mu: float | None = FRICTION):
        self.model, self.config, self.mu = model, config or SimConfig(), mu
        self.sim = Simulator(model, 0.0, None, self.config)
        self.events: list[SupportEvent] = []
        self.failure: Failure | None = None
        self.t = 0.0
        self._segments: list[Trajectory] = []
        self._double: tuple | None = None  # (q, dq, x0) while in double support
        self._resting_lift = 0.0
        self._front = 1

    # ---------------------------------------------------------------------- states
    def stand(self, q, x0: tuple[float, float] | None = None, t0: float = 0.0,
              dq=None, front: int | None = None):
        """Start in double support at ``q`` (at rest unless ``dq``), feet at ``x0``
        (default: where they touch at ``q``)."""
        self._flush()
        q = np.asarray(q, float)
        dq = np.zeros(self.model.n) if dq is None else np.asarray(dq, float)
        if x0 is None:
            x0 = (self.model.contact_x0(q, 1), self.model.contact_x0(q, 2))
        self._double = (q.copy(), dq.copy(), tuple(float(v) for v in x0))
        self.t = float(t0)
        if front is None:
            feet = [float(np.asarray(self.model.foot_point[leg](q)).ravel()[0])
                    for leg in (1, 2)]
            front = 1 if feet[0] >= feet[1] else 2
        self._front = front
        self.failure = None

    def reset(self, q0, dq0, stance: int, t0: float = 0.0, x0: float | None = None):
        """Start in single stance (``Simulator.reset``)."""
        self._flush()
        self._double = None
        self.sim.reset(q0, dq0, stance, t0, x0)
        self.t, self.failure = float(t0), self.sim.failure

    @property
    def double_support(self) -> bool:
        return self._double is not None

    @property
    def stance(self) -> int:
        """The stance leg; in double support the front foot's."""
        return self._front if self._double is not None else self.sim.stance

    @property
    def x0(self):
        """The feet's ground references: (x0_1, x0_2) in double support, the stance
        foot's in single stance."""
        return self._double[2] if self._double is not None else self.sim.x0

    @property
    def state(self) -> State:
        if self._double is not None:
            q, dq, _ = self._double
            return State(self.t, q.copy(), dq.copy(), self._front)
        return self.sim.state

    def contact_forces(self, torques) -> np.ndarray:
        """Double support: [t_1, n_1, t_2, n_2] (N) under ``torques`` now."""
        if self._double is None:
            raise ValueError("contact_forces is for double support")
        q, dq, x0 = self._double
        return self._phase(x0, torques).accelerations(self.t, q, dq)[1]

    # ---------------------------------------------------------------------- driving
    def advance(self, duration: float, torques=None) -> list[SupportEvent]:
        """Hold ``torques`` (4,) for ``duration`` s through any contact changes; the
        events passed. Stops at a failure (``failure``)."""
        tau = np.zeros(4) if torques is None else np.asarray(torques, float)
        if tau.shape != (4,) or not all_finite(tau):
            self.failure = Failure(NONFINITE, self._steps(), self.t,
                                   f"torques {tau!r} are not 4 finite numbers")
            return []
        return self._drive(duration, tau, None, max_steps=None)

    def hold(self, duration: float, controller: Controller,
             resting_lift: float = 0.0) -> list[SupportEvent]:
        """``duration`` s under ``controller`` (continuously in double support). With
        ``resting_lift`` (m/s) > 0 the robot is meant to stand: a foot that lifts off
        and comes down again lands as a touchdown (see ``step``), behind the other foot
        too (where walking calls it a scuff)."""
        self._resting_lift = resting_lift
        try:
            return self._drive(duration, None, controller, max_steps=None)
        finally:
            self._resting_lift = 0.0

    def step(self, controller: Controller, limit: float | None = None,
             resting_lift: float = 0.0) -> list[SupportEvent]:
        """Under ``controller`` until the next heelstrike or touchdown (or ``limit`` s,
        default the config's ``max_step_time``). ``resting_lift`` (m/s): a heelstrike
        whose trailing foot leaves the impact this slowly is a touchdown too (a resting
        contact: at 0.01 m/s the foot would rise v^2 / 2g = 5 um and land again)."""
        self._resting_lift = resting_lift
        try:
            return self._drive(limit or self.config.max_step_time, None, controller,
                               max_steps=1)
        finally:
            self._resting_lift = 0.0

    def _drive(self, duration, tau, controller, max_steps) -> list[SupportEvent]:
        done: list[SupportEvent] = []
        end = self.t + duration
        while self.failure is None and self.t < end - 1e-12:
            if max_steps is not None and sum(e.kind != "liftoff" for e in done) >= max_steps:
                break
            if self._double is not None:
                event = self._double_phase(end - self.t, tau, controller)
            else:
                event = self._single_phase(end - self.t, tau, controller)
            if event is not None:
                done.append(event)
                self.events.append(event)
        return done

    def _steps(self) -> int:
        """Heelstrikes and touchdowns so far (a failure's step number)."""
        return sum(e.kind != "liftoff" for e in self.events)

    def _phase(self, x0, torques) -> DoubleSupport:
        return DoubleSupport(self.model, x0, torques, 0.0, self.mu,
                             self.config.fall_height)

    def _double_phase(self, duration, tau, controller) -> SupportEvent | None:
        assert self._double is not None
        q, dq, x0 = self._double
        source = tau if controller is None else (
            lambda t, qi, dqi: controller.torques(State(t, qi, dqi, self._front)))
        phase = self._phase(x0, source)
        t0 = self.t
        forces = phase.accelerations(t0, q, dq)[1]
        if min(forces[1], forces[3]) <= 0:  # the torques pull a foot off at once
            leaving = 1 if forces[1] <= forces[3] else 2
            return self._lift(leaving, q, dq, x0)
        run = phase.run(q, dq, duration)
        t = t0 + run.t
        taus = np.array([np.asarray(tau if controller is None else
                                    controller.torques(State(ti, qi, dqi, self._front)), float)
                         for ti, qi, dqi in zip(t, run.q, run.dq, strict=True)])
        self._segments.append(Trajectory(t, run.q, run.dq, taus, run.forces,
                                         np.zeros(len(t), int)))
        self.t = float(t[-1])
        self._double = (run.q[-1].copy(), run.dq[-1].copy(), x0)
        if run.event in LIFTOFF:
            return self._lift(LIFTOFF.index(run.event) + 1, run.q[-1], run.dq[-1], x0)
        if run.event == FALL or run.event in SLIP:
            what = "the hip fell" if run.event == FALL else f"foot {run.event[-1]} slipped"
            self.failure = Failure(FALL if run.event == FALL else "slip",
                                   self._steps(), self.t, f"double support: {what}")
        return None

    def _lift(self, leaving: int, q, dq, x0) -> SupportEvent:
        stays = 2 if leaving == 1 else 1
        self._double = None
        self.sim.reset(q, dq, stays, self.t, x0[stays - 1])
        self.failure = self.sim.failure
        return SupportEvent("liftoff", self.t, stays, float(q[HIP_X]))

    def _single_phase(self, duration, tau, controller) -> SupportEvent | None:
        sim = self.sim
        steps_before = len(sim.steps)
        if controller is None:
            sim.advance(duration, tau, max_steps=1)
        else:
            sim.controller = controller
            self._run_controlled(duration)
        self.t = sim.t
        if len(sim.steps) == steps_before:
            if sim.failure is not None and sim.failure.kind == SCUFF and self._resting_lift > 0:
                # standing: the lifted foot came down behind, before any impact
                q, dq = sim._world_state()
                return self._land(q, dq, sim.failure.time, other_leg(sim.stance))
            if sim.failure is not None:
                self.failure = sim.failure
            return None
        strike = sim.steps[-1]
        if sim.failure is not None and sim.failure.kind == NO_LIFTOFF:
            return self._touchdown(strike.time)
        if sim.failure is None and self._resting_lift > 0 and \
                self.trailing_lift() <= self._resting_lift:
            return self._touchdown(strike.time)
        self.failure = sim.failure
        return SupportEvent("heelstrike", strike.time, strike.new_stance, strike.hip_x)

    def _run_controlled(self, duration):
        """The simulator under its controller for ``duration`` s or one heelstrike (its
        ``run`` restarts the recording, so the periods are stepped here)."""
        sim = self.sim
        end = sim.t + duration
        ctrl = sim.controller
        steps = len(sim.steps)
        law = compiled.compiled_law(ctrl, self.model.n) \
            if sim.compiled_integrator() is not None else None
        if law is not None:  # the law runs in C, updated every period there (as run's)
            sim.advance(duration, _LawHold(law, ctrl.period, sim.t), max_steps=1)
            return
        while sim.failure is None and sim.t < end - 1e-12 and len(sim.steps) == steps:
            if ctrl.period <= 0:
                sim.advance(end - sim.t, sim._checked_torques, max_steps=1)
                continue
            state = sim.state
            tau = np.asarray(ctrl.torques(state), float)
            if tau.shape != (4,) or not all_finite(tau):
                sim.failure = Failure(NONFINITE, len(sim.steps), sim.t,
                                      f"controller returned {tau!r}")
                break
            sim.advance(min(ctrl.period, end - sim.t), tau, max_steps=1)

    def _touchdown(self, time: float) -> SupportEvent:
        """The heelstrike's foot landed and the trailing one stays: both held."""
        q, dq_single = self.sim._world_state()
        return self._land(q, dq_single, time, self.sim.stance)

    def _land(self, q, dq, time: float, landed: int) -> SupportEvent:
        """Both feet held from (q, dq) on: the impact that holds both, double support."""
        dq = self.both_feet_impact(q, dq)
        x0 = (self.model.contact_x0(q, 1), self.model.contact_x0(q, 2))
        self._flush()
        self._double = (q, dq, x0)
        feet = [float(np.asarray(self.model.foot_point[leg](q)).ravel()[0]) for leg in (1, 2)]
        self._front = 1 if feet[0] >= feet[1] else 2
        self.t = float(time)
        self.failure = None
        return SupportEvent("touchdown", time, 0, float(q[HIP_X]))

    def touch_down(self, max_gap: float) -> SupportEvent | None:
        """Single stance: put the swing foot down when its lowest point is within
        ``max_gap`` (m) of the ground (the gap left as the double-support constraint's
        offset, ``DoubleSupportRun.drift``), with the impact that holds both feet; None
        (nothing changed) when it is farther."""
        if self._double is not None or self.failure is not None:
            return None
        q, dq = self.sim._world_state()
        swing = other_leg(self.sim.stance)
        height = float(np.asarray(self.model.foot_point[swing](q)).ravel()[1])
        if height > max_gap:
            return None
        event = self._land(q, dq, self.t, swing)
        self.events.append(event)
        return event

    def trailing_lift(self) -> float:
        """Single stance: the normal speed (m/s) of the swing foot's lowest point."""
        q, dq = self.sim._world_state()
        jac = np.asarray(self.model.fast_kinematics[("swing_foot_jacobian", self.sim.stance)](q))
        return float((jac @ dq)[1])

    def both_feet_impact(self, q, dq) -> np.ndarray:
        """The rates after a plastic impact holding both feet (KKT: M-orthogonal
        projection of ``dq`` onto J_1^T v = 0, J_2^T v = 0)."""
        m = self.model
        M = m.mass_matrix(q)
        J = np.hstack([m.jacobian(q, 1), m.jacobian(q, 2)])
        nc = J.shape[1]
        kkt = np.block([[M, -J], [J.T, np.zeros((nc, nc))]])
        sol = np.linalg.solve(kkt, np.concatenate([M @ dq, np.zeros(nc)]))
        return sol[:m.n]

    # ------------------------------------------------------------------ recording
    def _flush(self):
        """Keep the single-stance recording since the simulator's last reset."""
        if self._double is None and hasattr(self.sim, "_rec"):
            traj = self.sim.trajectory()
            if len(traj.t):
                self._segments.append(traj)
            self.sim.reset(*self.sim._world_state(), self.sim.stance, self.sim.t,
                           self.sim.x0)

    def trajectory(self) -> Trajectory:
        """Every sample since the first start, in time order; ``stance`` 0 marks
        double support. ``steps``: the heelstrikes and touchdowns."""
        self._flush()
        parts = [p for p in self._segments if len(p.t)]
        if not parts:
            empty = np.zeros((0, self.model.n))
            return Trajectory(np.zeros(0), empty, empty, np.zeros((0, 4)), np.zeros((0, 2)),
                              np.zeros(0, int), failure=self.failure)
        lam = [p.lam if p.lam.shape[1] == 4 else np.hstack([p.lam, np.full(
            (len(p.t), 4 - p.lam.shape[1]), np.nan)]) for p in parts]
        return Trajectory(np.concatenate([p.t for p in parts]),
                          np.vstack([p.q for p in parts]), np.vstack([p.dq for p in parts]),
                          np.vstack([p.tau for p in parts]), np.vstack(lam),
                          np.concatenate([np.asarray(p.stance, int) for p in parts]),
                          failure=self.failure)
