"""The mode manager's decisions per control period, without ROS: which library controller
answers each state, and when it switches (``control.modes.ModeMachine``).

The mode manager node (``nodes.mode_manager``) is this driver's thin wrapper: it hands
over each state and each operator command and publishes the decisions. Two starts:

* on UVG's cycle (``plans`` None): walking at ``start_a_star`` from the first state;
* from rest (``plans``: ``gait.rest.RestPlans``): standing in double support at the
  initiation plan's rest posture, held by ``control.stand.StandController``; a speed
  starts initiation (``control.plan_tracker.PlanTracker`` on the initiation plan, from
  the first state after the switch), whose landing on UVG's cycle at the plan's a*
  hands over to UVG; a stop first ramps a* to the stopping plan's and waits for a step
  within the settle tolerance of that cycle's speed, then the tracker on the stopping
  plan; its landing is held at the landing posture until every rate is below
  ``gait.from_rest.REST_RATE``: at rest, standing. The same rules and numbers as the
  library's ``gait.from_rest.rest_walk``, one control period at a time.

Walking: a heelstrike is the first state whose stance leg differs from the last one's;
the step's mean speed (hip advance over its period) goes to ``ModeMachine.heelstrike``,
and a speed change ramps a* by at most ``ramp_deg`` per step (``gait.commands.ramp``).
The UVG law of each a* is built once (``LawShelf``), in a thread when a command is
accepted, so the loop waits on a build only if the heelstrike comes first.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from uvg_ros.control.modes import (
    INITIATION,
    STANDING,
    STEADY,
    STOPPING,
    WALKING,
    ModeMachine,
    Phase,
    Refusal,
    Switch,
    WalkRequest,
)
from uvg_ros.control.uvg import UvgController
from uvg_ros.errors import UvgError
from uvg_ros.gait.commands import LawBank, ramp, ramp_length
from uvg_ros.gait.from_rest import REST_RATE
from uvg_ros.gait.speed_table import SpeedTable
from uvg_ros.model.equations import BipedModel
from uvg_ros.sim.controller import State


@dataclass(frozen=True)
class Decision:
    """One decision for /mode_change: a switch, a speed change or a refusal."""

    time_s: float
    step: int
    previous: str
    mode: str
    deactivate: tuple[str, ...]
    activate: tuple[str, ...]
    target_speed: float
    a_star: float
    refused: bool
    reason: str


class LawShelf:
    """``gait.commands.LawBank``'s UVG controllers by a* (rad), each built once;
    ``prepare`` builds missing ones in a background thread, ``get`` waits for it if it
    must. A law is built outside any lock, so a ``get`` of a law already made never
    waits for another's build."""

    def __init__(self, model: BipedModel, settings):
        self.bank = LawBank(model, settings)
        self.worker: threading.Thread | None = None

    def _build(self, a_stars):
        for a_star in a_stars:
            self.bank.controller(a_star)

    def prepare(self, a_stars):
        """Build the laws of ``a_stars`` in the background (after any build under way)."""
        previous = self.worker

        def work():
            if previous is not None:
                previous.join()
            self._build(a_stars)

        self.worker = threading.Thread(target=work, name="uvg-laws", daemon=True)
        self.worker.start()

    def get(self, a_star: float) -> UvgController:
        law = self.bank.built(a_star)
        if law is not None:
            return law
        if self.worker is not None:
            self.worker.join()
        return self.bank.controller(a_star)


class ModeDriver:
    """See the module docstring. ``decisions`` collects what to publish (the caller
    takes them with ``take``)."""

    def __init__(self, model: BipedModel, table: SpeedTable, settings, *,
                 start_a_star: float, start_speed: float, ramp_deg: float,
                 settle_tolerance: float, plans=None, torque_limit: float = 50.0):
        self.model, self.table, self.settings = model, table, settings
        self.ramp_deg, self.plans, self.torque_limit = ramp_deg, plans, torque_limit
        self.laws = LawShelf(model, settings)
        self.decisions: list[Decision] = []
        self.plan: list[float] = []      # the a* of the coming steps of a ramp
        self.steps_done = 0
        self.stance: int | None = None   # the stance leg of the last state
        self.step_start: tuple[float, float] | None = None  # (t, hip x) at the step's start
        self.stop_wanted = False         # a stop waits for the stopping plan's cycle
        self.landed = False              # stopping: the landing is being held
        self.tracker_due = False         # a plan tracker starts with the next state
        if plans is None:
            self.a_star = float(start_a_star)
            self.machine = ModeMachine(table.band, settle_tolerance=settle_tolerance,
                                       mode=WALKING, target_speed=start_speed,
                                       phases=[Phase(STEADY, 0.0, 0, start_speed)])
            self.active = self.laws.get(self.a_star)
            self._decide(0.0, "", WALKING, (), ("uvg",), start_speed, self.a_star, False,
                         f"starting on UVG's cycle at {start_speed:.3f} m/s")
            return
        from uvg_ros.control.stand import StandController
        from uvg_ros.gait.rest import cycle_step

        self.machine = ModeMachine(table.band, initiation_steps=1,
                                   settle_tolerance=settle_tolerance)
        self.a_star = plans.initiation.a_star
        q_stand, _ = plans.initiation.rest_state(model)
        self.active = StandController(model, q_stand, plans.initiation.standing_torques,
                                      torque_limit=torque_limit)
        self.stop_speed = cycle_step(model, plans.stopping.a_star, settings).speed
        self.laws.prepare([plans.initiation.a_star, plans.stopping.a_star])
        self._decide(0.0, "", STANDING, (), ("stand",), 0.0, 0.0, False,
                     "standing in static double support")

    # ------------------------------------------------------------------ operator side
    def command(self, request: WalkRequest):
        """An operator's request at its time (``ModeMachine.command``'s rules)."""
        machine = self.machine
        if request.is_stop and self.plans is None:
            return self._refuse(request, "stopping is not available: the run started on "
                                "UVG's cycle, without the stopping plan; still walking at "
                                f"{machine.target_speed:.3f} m/s")
        if not request.is_stop and any(sw.to_mode == STOPPING for sw in machine.switches):
            return self._refuse(request, f"{request.speed:g} m/s after a stop: a start from "
                                "the stopping posture has no plan (initiation starts from "
                                f"its own); still {machine.mode}")
        if request.is_stop and machine.mode == WALKING:
            # the stopping plan starts on its own cycle: approach it first
            self.stop_wanted = True
            self.plan = self._ramp(self.a_star, self.plans.stopping.a_star)
            return None
        outcome = machine.command(request, self.steps_done)
        if isinstance(outcome, Refusal):
            return self._refuse(request, outcome.reason)
        self.stop_wanted = False  # the latest request counts
        if isinstance(outcome, Switch):  # from standing: initiation, from the next state
            self._publish_switch(outcome, self.a_star)
            self.tracker_due = True
        elif request.speed is not None and machine.mode == WALKING and \
                (request.speed != machine.target_speed or self.plan):
            start = self.plan[-1] if self.plan else self.a_star
            self.laws.prepare(self._ramp(start, self.table.a_star_for(request.speed)))
        return outcome

    # -------------------------------------------------------------------- gait side
    def torques(self, state: State) -> np.ndarray:
        """The active controller's torques for ``state``; a heelstrike's or the rest's
        decision first (a switch acts on this very state)."""
        landed = self.stance is not None and state.stance != self.stance
        if landed:
            self._landing(state)
        if self.step_start is None or landed:
            self.step_start = (float(state.t), float(state.q[0]))
        self.stance = state.stance
        if self.tracker_due:
            self._track("initiation" if self.machine.mode == INITIATION else "stopping",
                        state.t)
        if self.machine.mode == STOPPING and self.landed and \
                float(np.max(np.abs(state.dq))) < REST_RATE:
            before = len(self.machine.switches)
            self.machine.at_rest(float(state.t), self.steps_done)
            self.landed = False
            for switch in self.machine.switches[before:]:  # at rest, and maybe off again
                self._publish_switch(switch, self.a_star if switch.to_mode == INITIATION
                                     else 0.0)
            self.tracker_due = self.machine.mode == INITIATION
        tau = np.asarray(self.active.torques(state), float)
        if tau.shape != (4,) or not np.all(np.isfinite(tau)):
            raise UvgError(f"the {self.machine.mode} controller returned {tau!r}")
        return tau

    def take(self) -> list[Decision]:
        out, self.decisions = self.decisions, []
        return out

    # ------------------------------------------------------------------- internals
    def _landing(self, state: State):
        assert self.step_start is not None
        t0, x0 = self.step_start
        period = float(state.t) - t0
        speed = (float(state.q[0]) - x0) / period if period > 0 else 0.0
        mode = self.machine.mode
        if mode == STANDING:
            return  # both feet hold: no step (the front foot changes with a landing only)
        step = self.steps_done
        self.steps_done += 1
        if mode == STOPPING:  # the stopping step landed: hold the landing posture
            from uvg_ros.control.stand import StandController
            from uvg_ros.gait.standing import holding

            self.active = StandController(self.model, state.q,
                                          holding(self.model, state.q)[0],
                                          torque_limit=self.torque_limit)
            self.landed = True
            return
        if mode == INITIATION:
            self.a_star = self.plans.initiation.a_star
        if self.stop_wanted and not self.plan and \
                abs(speed - self.stop_speed) <= self.machine.settle_tolerance * self.stop_speed:
            self.machine.command(WalkRequest(float(state.t), None), self.steps_done)
            self.stop_wanted = False
        switch = self.machine.heelstrike(float(state.t), step, speed)
        if switch is not None and switch.to_mode == WALKING:
            self.plan = self._ramp(self.a_star, self.table.a_star_for(switch.target_speed))
        if switch is not None and switch.to_mode == STOPPING:
            self._publish_switch(switch, self.plans.stopping.a_star)
            self.tracker_due = True
            return
        if self.plan:
            self.a_star = self.plan.pop(0)
        self.active = self.laws.get(self.a_star)
        if switch is not None:
            self._publish_switch(switch, self.table.a_star_for(switch.target_speed))

    def _track(self, kind: str, t: float):
        from uvg_ros.control.plan_tracker import PlanTracker

        plan = self.plans.initiation if kind == "initiation" else self.plans.stopping
        self.active = PlanTracker(self.model, plan, float(t), torque_limit=self.torque_limit)
        self.tracker_due = False

    def _ramp(self, a_from: float, a_to: float) -> list[float]:
        if abs(a_to - a_from) < 1e-12:
            return []
        return ramp(a_from, a_to, ramp_length(a_from, a_to, 1, self.ramp_deg))

    def _refuse(self, request: WalkRequest, reason: str) -> Refusal:
        mode = self.machine.mode
        self._decide(request.time_s, mode, mode, (), (), self.machine.target_speed,
                     self.a_star, True, reason)
        return Refusal(request.time_s, request, reason)

    def _publish_switch(self, switch: Switch, a_star: float):
        self._decide(switch.time_s, switch.from_mode, switch.to_mode, switch.deactivate,
                     switch.activate, switch.target_speed, a_star, False, switch.reason)

    def _decide(self, time_s, previous, mode, deactivate, activate, target, a_star,
                refused, reason):
        self.decisions.append(Decision(float(time_s), int(self.steps_done), previous, mode,
                                       tuple(deactivate), tuple(activate), float(target),
                                       float(a_star), bool(refused), reason))
