"""Hybrid simulator: single-stance flow, located heelstrike, impact, leg switch.

The simulator integrates the minimal single-stance coordinates of a ``BipedModel``
(joint angles and rates; the hip follows from the rolling constraint) with SciPy's
adaptive Dormand-Prince, locating every event as a root of one of the named guards of
``uvg_ros.sim.events``. A run ends in one of ``FAILURES``:

* ``heelstrike`` (no failure): swing-foot height crosses 0 downwards while the swing
  foot is ahead of the stance foot -> plastic impact (eq. 18), leg switch, next step;
* ``scuff``: the same crossing with the swing foot behind (or at) the stance foot;
* ``no_liftoff``: the trailing foot does not leave the ground after an impact;
* ``knee_buckle``: the stance knee flexes past ``buckle_deg``, or the swing knee leaves
  the knee's range;
* ``fall``: hip height below ``fall_height`` x leg length, the stance foot's normal
  force turns negative (it would lift), the stance foot rolls off its contour, or no
  heelstrike within ``max_step_time``;
* ``nonfinite``: the state or a controller output is not finite.

A failure ends the run: it is reported with step, time and detail, never skipped.
The controller is a ``uvg_ros.sim.controller.Controller``; its output is held
(zero-order hold) over each control period.

Two integrators give the same runs (``SimConfig.integrator``): ``"compiled"`` (the
default) integrates each phase in generated C (``uvg_ros.sim.compiled``: SciPy's DOP853
with guard location and recording inside one C call, a compiled controller law
evaluated there too); ``"scipy"`` is the reference, SciPy's ``solve_ivp`` with the
guards as Python events (``uvg_ros.sim.reference``). The compiled path needs a C
compiler and handles held torques and compiled laws; a controller evaluated
continuously in Python (period 0, no compiled law), a ``method`` other than DOP853, or
a machine without a compiler use the reference path. What a run records (steps,
failure, samples: ``uvg_ros.sim.trajectory``) is importable from here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from uvg_ros.errors import ControllerError
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.finite import all_finite
from uvg_ros.model.names import HIP_X, HIP_Y, other_leg
from uvg_ros.model.push import PushOutcome, hip_push
from uvg_ros.sim import compiled
from uvg_ros.sim.controller import Controller, State
from uvg_ros.sim.events import (
    FAILURES,
    FALL,
    HEELSTRIKE,
    NO_LIFTOFF,
    NONFINITE,
    PASS,
    SCUFF,
    Guard,
    Signals,
    signals_at,
    stance_guards,
    touchdown,
)
from uvg_ros.sim.reference import ReferencePhase
from uvg_ros.sim.terrain import Terrain
from uvg_ros.sim.trajectory import (
    Failure,
    FinalState,
    PhaseStop,
    Recorder,
    StepEvent,
    Trajectory,
)

__all__ = ["FAILURES", "INTEGRATORS", "Failure", "FinalState", "SimConfig", "Simulator",
           "StepEvent", "Trajectory"]

#: SimConfig.integrator values.
INTEGRATORS = ("compiled", "scipy")
#: Phase integrations in a row that leave the run where it was (no time passed, no
#: event) before it is declared stuck: a phase that cannot advance would otherwise be
#: asked again for ever, its recording growing.
STALLED_CALLS = 10


@dataclass(frozen=True)
class SimConfig:
    """Integration and failure-detection settings (SI units)."""

    rtol: float = 1e-9
    atol: float = 1e-10
    max_step_time: float = 3.0       # s without a heelstrike -> fall
    fall_height: float = 0.5         # fraction of leg length
    buckle_deg: float = 15.0         # stance-knee flexion that counts as buckling
    record_dt: float = 0.005         # s between recorded samples (passive runs)
    max_solver_step: float = 0.01    # s; keeps the kneecap contact resolved
    lock_kneecaps: bool = True       # knees on their caps are rigid stops in impacts
    # Explicit Dormand-Prince 8(5,3): with the compiled right-hand side it beats the
    # implicit methods even while a knee rests on its stiff cap (benchmarked).
    method: str = "DOP853"
    # "compiled": phases integrated in generated C (DOP853); "scipy": the reference.
    integrator: str = "compiled"

    def __post_init__(self):
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"SimConfig.integrator must be one of {INTEGRATORS} "
                             f"(got {self.integrator!r})")


class Simulator:
    """Runs a ``BipedModel`` on a slope ``a`` (rad) with an optional controller.

    Two ways to drive it: ``run()`` for a whole batch with the controller given here,
    or ``reset()`` then ``advance(duration, torques)`` repeatedly, which is what a
    lockstep ROS node does (the controller then lives in another process).
    """

    def __init__(self, model: BipedModel, slope: float, controller: Controller | None = None,
                 config: SimConfig | None = None, record: bool = True,
                 terrain: Terrain | None = None):
        self.model, self.slope = model, float(slope)
        #: Uneven ground (``sim.terrain``); None: flat, the guards as they always are.
        self.terrain = terrain
        self.controller = controller
        self.config = config or SimConfig()
        self.record = record
        touch, *failures = stance_guards(model, self.config.fall_height,
                                         self.config.buckle_deg)
        #: The guard that ends a step, and its reverse, watched while the swing foot is
        #: below the ground (the compass-gait convention lets it pass through).
        self._touchdown, self._resurface = touch, touch.reversed("swing_foot_up")
        #: The failure guards, in the order they are checked at the start of a phase.
        self.guards: tuple[Guard, ...] = tuple(failures)
        self._watch: tuple | None = None  # (first guard, guards, the tuple: see _watched)
        self.failure: Failure | None = None
        #: The C integrator once looked for (False: none, the reference path is used).
        self._stance_integrator: compiled.StanceIntegrator | None | bool = None

    # -------------------------------------------------------------------- stepping API
    def reset(self, q0, dq0, stance: int, t0: float = 0.0, x0: float | None = None):
        """Start from full state (q0, dq0) on ``stance``. ``x0`` is the stance foot's
        ground reference; by default the one that makes the rolling constraint hold at
        q0 (the hip position in q0 is kept)."""
        m = self.model
        q0, dq0 = np.asarray(q0, float), np.asarray(dq0, float)
        self.t, self.stance, self.step_start = float(t0), int(stance), float(t0)
        self.z = m.reduced_from_state(q0, dq0)
        self.x0 = m.contact_x0(q0, stance) if x0 is None else float(x0)
        # Where the stance foot touches now: the run starts just after a heelstrike.
        self.strike_x = self._contact_x(q0, stance)
        self.steps: list[StepEvent] = []
        self.failure = None
        self._rec = Recorder(m)
        #: The stance patch's height (m above the start's) and the swing foot's zone
        #: on the terrain (0: over the patch behind, 1: the stance foot's, 2: ahead;
        #: None: to be read from the state).
        self.ground = 0.0
        self._zone: int | None = None
        self._state_key: tuple | None = None
        self._state: State | None = None
        self._below = False
        if not (np.all(np.isfinite(self.z)) and math.isfinite(self.x0)):
            self.failure = Failure(NONFINITE, 0, self.t, "initial state is not finite")

    @property
    def state(self) -> State:
        """The full state now. Cached until t, z, the stance or x0 change: a node reads
        it several times per control period. Its arrays are read-only for that reason."""
        key = self._key()
        if self._state is None or self._state_key != key:
            return self._cache_state(key, *self._world_state())
        return self._state

    def _world_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, dq) now, the hip's height above the start's ground (the integrators work
        in the stance patch's frame)."""
        q, dq = self.model.state_from_reduced(self.z, self.stance, self.x0)
        q[HIP_Y] += self.ground
        return q, dq

    def _key(self) -> tuple:
        return (self.t, self.stance, self.x0, self.z.tobytes())

    def _cache_state(self, key: tuple, q: np.ndarray, dq: np.ndarray) -> State:
        q.flags.writeable = dq.flags.writeable = False
        self._state_key, self._state = key, State(self.t, q, dq, self.stance)
        return self._state

    def _watched(self) -> tuple[Guard, ...]:
        """The guards of the phase: touchdown (its reverse while the swing foot is below
        the ground), then the failure guards. The same tuple while they stay the same:
        the C driver rewrites its guard table only for another tuple, and rewriting it
        every control period took a period of the kneed biped's 1 kHz walk from ~52-56
        to ~60 us (offline)."""
        if self.terrain is not None:
            return self._terrain_watched()
        first = self._resurface if self._below else self._touchdown
        if self._watch is None or self._watch[0] is not first or self._watch[1] is not self.guards:
            self._watch = (first, self.guards, (first, *self.guards))
        return self._watch[2]

    # ---------------------------------------------------------------------- terrain
    def _rise(self, zone: int) -> float:
        """Height (m) of the patch under the swing foot in ``zone``, above the stance
        patch."""
        assert self.terrain is not None
        footfall = len(self.steps) + zone - 1  # behind: the last footfall's patch
        return self.terrain.height(footfall) - self.ground

    def _terrain_watched(self) -> tuple[Guard, ...]:
        """The touchdown guard over the zone's patch, the next edge (none past the
        last), then the failure guards."""
        assert self.terrain is not None
        zone = self._zone
        if zone is None:
            ahead = signals_at(self.model, self.stance, self.z).swing_ahead
            edge = self.terrain.edge_distance
            zone = self._zone = 0 if ahead < -edge else 1 if ahead < edge else 2
        key = (zone, len(self.steps), self._below)
        if self._watch is None or self._watch[0] != key:
            base = self._resurface if self._below else self._touchdown
            guards = [replace(base, limit=self._rise(zone))]
            if zone < 2:
                at = (zone * 2 - 1) * self.terrain.edge_distance
                guards.append(Guard(TERRAIN_EDGE, "swing_ahead", -1.0, at, None,
                                    lambda s: "the swing foot passed a patch's edge"))
            self._watch = (key, self.guards, (*guards, *self.guards))
        return self._watch[2]

    def _edge(self, crossed: Signals) -> None:
        """The swing foot passed onto the next patch: a trip when it is below its top."""
        assert self._zone is not None
        riser = self._rise(self._zone + 1) - self._rise(self._zone)
        self._zone += 1
        rise = self._rise(self._zone)
        if crossed.swing_height < rise:
            raise PhaseStop(SCUFF, f"swing foot tripped on the edge of a {riser * 1000:.1f} "
                            f"mm step up, {(rise - crossed.swing_height) * 1000:.1f} mm "
                            "below the top", self.t)

    def advance(self, duration: float, torques=None, max_steps: int | None = None) -> list:
        """Integrate ``duration`` seconds holding motor ``torques`` (4,) (or calling a
        function ``torques(State) -> (4,)`` continuously), through any heelstrikes.

        Stops early at a failure (``self.failure``) or after ``max_steps`` heelstrikes.
        Returns the StepEvents completed during the call.
        """
        done: list[StepEvent] = []
        if self.failure is not None:
            return done
        t_end = self.t + duration
        source = torques
        if not callable(torques) and not isinstance(torques, _LawHold):
            source = np.zeros(4) if torques is None else np.asarray(torques, float)
            if source.shape != (4,) or not all_finite(source):
                self.failure = Failure(NONFINITE, len(self.steps), self.t,
                                       f"torques {source!r} are not 4 finite numbers")
                return done
        stalled = 0
        while self.t < t_end - 1e-12 and (max_steps is None or len(done) < max_steps):
            before = (self.t, self._below)
            try:
                struck = self._integrate(t_end, source)
            except PhaseStop as stop:
                self.failure = Failure(stop.kind, len(self.steps), stop.t, stop.detail)
                break
            if struck:
                done.append(self._heelstrike())
                if self.failure is not None:
                    break
            stalled = stalled + 1 if not struck and (self.t, self._below) == before else 0
            if stalled >= STALLED_CALLS:
                self.failure = Failure(NONFINITE, len(self.steps), self.t,
                                       f"integrator failed: no progress at t={self.t:.4f} s "
                                       f"in {STALLED_CALLS} phases in a row")
                break
        return done

    def _on_period(self, t: float) -> float:
        """``t`` moved on to the controller's next period boundary (a held torque is
        computed from the state at a boundary; a push between two would change the
        state under a torque already chosen). Unchanged without a period."""
        period = getattr(self.controller, "period", 0.0) or 0.0
        if period <= 0 or t <= self.t:
            return t
        return self.t + math.ceil((t - self.t) / period - 1e-9) * period

    def push(self, impulse) -> PushOutcome | None:
        """An impulse (x, y) N s at the hip now (``model.push.hip_push``): the rates
        jump, the stance foot held. The recording gets two samples at this time, the
        state before and the state after, as at a heelstrike; None after a failure."""
        if self.failure is not None:
            return None
        q, dq = self.model.state_from_reduced(self.z, self.stance, self.x0)
        out = hip_push(self.model, q, dq, self.stance, impulse)
        self.z = self.model.reduced_from_state(q, out.dq)
        if not all_finite(self.z):
            self.failure = Failure(NONFINITE, len(self.steps), self.t,
                                   f"the push {impulse} left a state that is not finite")
        if self.record and self._rec.last_time() != self.t:
            # the state the push met, where the call that ended here did not record its
            # end (the reference path's segments are [t0, t1)); the next call records
            # its start, the state the push left
            self._rec.add_event_sample(self.t, q, dq, self.stance)
        return out

    def trajectory(self) -> Trajectory:
        """Everything recorded since reset()."""
        traj = self._rec.finish()
        traj.steps, traj.failure = list(self.steps), self.failure
        traj.final = FinalState(self.t, *self._world_state(), self.stance, self.x0)
        return traj

    # -------------------------------------------------------------------- batch API
    def run(self, q0, dq0, stance: int, steps: int, t0: float = 0.0,
            x0: float | None = None, on_step=None, pushes=()) -> Trajectory:
        """Simulate up to ``steps`` heelstrikes with this simulator's controller;
        ``on_step(event)`` after each (progress): the same trajectory, one step per call.
        ``pushes``: (time s, (x, y) N s) hip impulses, each applied at the first moment
        the run reaches its time (a held controller's next period boundary); zero ones
        are left out."""
        self.reset(q0, dq0, stance, t0, x0)
        # A push of zero is no push: the run is the undisturbed one, bit for bit (ending
        # an integration call at a push moves the integrator's steps by ~1e-13).
        pending = sorted((self._on_period(float(t)), impulse) for t, impulse in pushes
                         if np.any(np.asarray(impulse, float) != 0))
        ctrl = self.controller
        limit = self.config.max_step_time
        hold = None
        if ctrl is not None and self.compiled_integrator() is not None:
            law = compiled.compiled_law(ctrl, self.model.n)
            hold = _LawHold(law, ctrl.period, self.t) if law is not None else None
        reported = 0
        while self.failure is None and len(self.steps) < steps:
            if pending and self.t >= pending[0][0] - 1e-12:
                self.push(pending.pop(0)[1])
                continue
            # a push ends the call that reaches it
            until = pending[0][0] - self.t if pending else math.inf
            remaining = steps - len(self.steps)
            if on_step is not None:
                for event in self.steps[reported:]:
                    on_step(event)
                reported = len(self.steps)
            # A call that runs to the next heelstrikes stops after one when reporting.
            through = 1 if on_step is not None else remaining
            if ctrl is None:
                self.advance(min(limit * through, until), None, max_steps=through)
            elif hold is not None:  # the law runs in C, updated every period there
                self.advance(min(limit * through, until), hold, max_steps=through)
            elif ctrl.period <= 0:
                self.advance(min(limit * through, until), self._checked_torques,
                             max_steps=through)
            else:
                try:
                    tau = self._checked_torques(self.state)
                except PhaseStop as stop:
                    self.failure = Failure(stop.kind, len(self.steps), stop.t, stop.detail)
                    break
                self.advance(ctrl.period, tau, max_steps=remaining)
        if on_step is not None:
            for event in self.steps[reported:]:
                on_step(event)
        return self.trajectory()

    def compiled_integrator(self) -> compiled.StanceIntegrator | None:
        """The C integrator this simulator uses, or None when it uses the reference
        path (``integrator="scipy"``, a method other than DOP853, or no C compiler)."""
        if self._stance_integrator is None:
            cfg = self.config
            lib = None
            if cfg.integrator == "compiled" and cfg.method == "DOP853":
                lib = compiled.library(self.model)
            self._stance_integrator = False if lib is None else compiled.StanceIntegrator(
                self.model, self.slope, cfg.rtol, cfg.atol, cfg.max_solver_step, lib)
        found = self._stance_integrator
        return found if isinstance(found, compiled.StanceIntegrator) else None

    # -------------------------------------------------------------------- internals
    def _checked_torques(self, state):
        try:
            tau = np.asarray(self.controller.torques(state), dtype=float)
        except ControllerError as err:
            raise PhaseStop(NONFINITE, str(err), state.t) from None
        if tau.shape != (4,) or not np.all(np.isfinite(tau)):
            raise PhaseStop(NONFINITE, f"controller returned {tau!r} (need 4 finite torques)",
                        state.t)
        return tau

    def _heelstrike(self) -> StepEvent:
        m = self.model
        # the patch it lands on (read before this footfall is counted); a foot that comes
        # down short of the edge ahead lands on the stance foot's patch
        landing = self._rise(2) if self.terrain is not None and self._zone == 2 else 0.0
        q, dq = m.state_from_reduced(self.z, self.stance, self.x0)
        new = other_leg(self.stance)
        dq_plus = m.heelstrike(q, dq, new, self.config.lock_kneecaps)[0]
        loss = m.kinetic_energy(q, dq) - m.kinetic_energy(q, dq_plus)
        self.x0 = m.contact_x0(q, new)
        # step length: from the last heelstrike's footprint to this one's
        new_contact = self._contact_x(q, new)
        event = StepEvent(len(self.steps) + 1, self.t, float(q[HIP_X]),
                          new_contact - self.strike_x, self.t - self.step_start, loss, new)
        self.strike_x = new_contact
        self.steps.append(event)
        if self.record:
            self._rec.add_event_sample(self.t, q, dq_plus, new)
        self.stance, self.z, self.step_start = new, m.reduced_from_state(q, dq_plus), self.t
        self._below = False
        if self.terrain is not None:
            self.ground += landing
            self._rec.ground, self._zone = self.ground, None
        jac = np.asarray(m.fast_kinematics[("swing_foot_jacobian", new)](q))
        lift = float((jac @ dq_plus)[1])
        if lift <= 0:
            self.failure = Failure(NO_LIFTOFF, len(self.steps), self.t,
                                   f"trailing foot leaves the impact with normal speed "
                                   f"{lift:.3g} m/s (it would stay on the ground)")
        return event

    def _contact_x(self, q, leg) -> float:
        """Ground x (m) of leg's foot contact point at configuration q."""
        return float(np.ravel(np.asarray(self.model.fast_kinematics[("foot_point", leg)](q)))[0])

    def _integrate(self, t_end, torques) -> bool:
        """Integrate the current stance phase to ``t_end`` or its first event.

        ``torques`` is a held (4,) array, a ``_LawHold`` or a function of State. Returns
        True when the phase ends in a heelstrike (state left just before the impact);
        raises PhaseStop on a failure.
        """
        integrator = self.compiled_integrator()
        if integrator is not None and not callable(torques):
            return self._integrate_compiled(integrator, t_end, torques)
        if isinstance(torques, _LawHold):  # (only made when the C integrator exists)
            raise RuntimeError("a compiled law needs the compiled integrator")
        return self._integrate_reference(t_end, torques)

    def _integrate_reference(self, t_end, torques) -> bool:
        """``_integrate`` on SciPy's solve_ivp (``reference.ReferencePhase``)."""
        cfg = self.config
        phase = ReferencePhase(self.model, self.slope, self.stance, self.x0, torques)
        watched = self._watched()
        # A guard only fires on a crossing, so a limit already passed at the start of
        # the phase (a bad initial state, or right after an impact) is caught here.
        now = phase.signals(self.t, self.z)
        for guard in self.guards:
            if guard.value(now) < 0:
                raise PhaseStop(guard.kind, guard.describe(now), self.t)
        t_limit = self.step_start + cfg.max_step_time
        stop_at = min(t_end, t_limit)
        sol = phase.solve(self.t, stop_at, self.z, watched, cfg)
        hit = [i for i, te in enumerate(sol.t_events) if len(te)]
        t_stop = min(sol.t_events[i][0] for i in hit) if hit else stop_at
        if self.record:
            self._rec.add_segment(sol, self.t, float(t_stop), self.stance, self.x0,
                                  phase.tau_of, self, self._record_dt())
        if not hit:
            self.t, self.z = stop_at, sol.y[:, -1]
            if not np.all(np.isfinite(self.z)):
                raise PhaseStop(NONFINITE, f"state became non-finite at t={self.t:.4f} s",
                                self.t)
            self._check_step_time(t_limit)
            return False
        i = min(hit, key=lambda j: sol.t_events[j][0])
        te, ze = float(sol.t_events[i][0]), sol.y_events[i][0]
        self.t, self.z = te, ze
        return self._crossed(watched[i], phase.signals(te, ze))

    def _check_step_time(self, t_limit: float):
        """Raise PhaseStop (a fall) when the step has lasted its ``max_step_time``."""
        if self.t >= t_limit - 1e-12:
            raise PhaseStop(FALL, f"no heelstrike within {self.config.max_step_time:g} s "
                            f"of the step's start (step {len(self.steps) + 1})", self.t)

    def _crossed(self, guard: Guard, crossed: Signals) -> bool:
        """What the crossing of ``guard`` at the current state means: True for a
        heelstrike, False for a pass through the ground; raises PhaseStop on a failure."""
        te = self.t
        if guard.name == TERRAIN_EDGE:
            self._edge(crossed)
            return False
        if guard.kind is not None:
            raise PhaseStop(guard.kind, guard.describe(crossed), te)
        m = self.model
        outcome, detail = touchdown(crossed, te - self.step_start, below=self._below,
                                    leg_length=m.params.leg_length,
                                    scuff_check=m.params.scuff_check)
        if outcome == PASS:
            self._below = not self._below
            return False
        if outcome == HEELSTRIKE:
            return True
        raise PhaseStop(outcome, detail, te)

    def _record_dt(self) -> float:
        """s between recorded samples: ``record_dt``, or the control period if shorter."""
        dt = self.config.record_dt
        ctrl = self.controller
        if ctrl is not None and ctrl.period > 0:
            dt = min(dt, ctrl.period)
        return dt

    def _integrate_compiled(self, integrator: compiled.StanceIntegrator, t_end,
                            torques) -> bool:
        """``_integrate`` in one C call: held ``torques`` (4,) or a ``_LawHold``."""
        cfg = self.config
        watched = self._watched()
        t_limit = self.step_start + cfg.max_step_time
        if isinstance(torques, _LawHold):
            law, period, t_update, held = (torques.law, torques.period, torques.t_update,
                                           torques.tau)
        else:
            law, period, t_update, held = None, 0.0, 0.0, torques
        z = np.array(self.z, dtype=float)
        out, t, tau, t_update, samples = integrator.integrate(
            z, self.stance, self.x0, self.t, t_end, t_limit, watched, held,
            self._record_dt() if self.record else 0.0, law, period, t_update)
        if isinstance(torques, _LawHold):
            torques.tau, torques.t_update = tau, t_update
        if len(samples):
            self._rec.add_block(samples, self.stance)
        self.t, self.z = t, z
        # the C call's full state at z: what ``state`` would reconstruct, computed there
        q = integrator.q.copy()
        q[HIP_Y] += self.ground
        self._cache_state(self._key(), q, integrator.dq.copy())
        code = out.code
        if code == compiled.REACHED:
            self._check_step_time(t_limit)
            return False
        if code == compiled.GUARD:
            return self._crossed(watched[out.guard], out.signals)
        if code == compiled.START_VIOLATION:
            guard = watched[out.guard]
            raise PhaseStop(guard.kind, guard.describe(out.signals), self.t)
        if code == compiled.NONFINITE_RHS:
            raise PhaseStop(NONFINITE, f"non-finite acceleration at t={out.t_fail:.4f} s",
                        out.t_fail)
        if code == compiled.NONFINITE_STATE:
            raise PhaseStop(NONFINITE, f"state became non-finite at t={self.t:.4f} s", self.t)
        if code == compiled.NONFINITE_TORQUE:
            raise PhaseStop(NONFINITE, f"controller returned {tau!r} (need 4 finite torques)",
                        out.t_fail)
        raise PhaseStop(NONFINITE, "integrator failed: Required step size is less than "
                    "spacing between numbers.", self.t)


#: Name of the guard that fires when the swing foot passes a terrain patch's edge.
TERRAIN_EDGE = "terrain_edge"


class _LawHold:
    """A compiled controller law ({stance: compiled (q, dq) -> tau}) run in C with zero-order
    hold ``period`` (s; 0 continuously): the torques held now and the next update time
    (s), carried from one C call to the next."""

    def __init__(self, law: dict, period: float, t_update: float):
        self.law, self.period, self.t_update = law, float(period), float(t_update)
        self.tau = np.zeros(4)
