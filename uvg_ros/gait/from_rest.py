"""From standing to walking to standing: a ModeMachine driving the double-support sim.

``rest_walk`` starts in static double support at the initiation plan's rest posture
(held by ``control.stand.StandController``) and follows a schedule of requests
(``control.modes.parse_schedule``) through the modes of ``control.modes``:

* ``standing``: double support, the posture held until a speed is requested;
* ``initiation``: ``control.plan_tracker.PlanTracker`` on the initiation plan
  (``optim.transient``): its first torques lift the rear foot (the double-support
  phase ends at that foot's zero normal force) and its one step ends in UVG's
  pre-impact state; the simulator's heelstrike lands it on UVG's cycle at the plan's
  a*, where UVG takes over;
* ``walking``: UVG, a* ramped at heelstrikes to the commanded speed's
  (``gait.commands``: ``RAMP_DEG_PER_STEP``);
* ``stopping``: a stop first brings a* back to the stopping plan's (its step starts on
  that cycle's section) and waits for a step within the settle tolerance of that
  cycle's speed; then the tracker on the stopping plan, whose landing leaves the
  trailing foot on the ground (``sim.support``'s touchdown), and double support held
  at the landing posture until every rate is below ``REST_RATE``;
* ``standing`` again: at rest, statically held (``gait.standing.check_static``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uvg_ros import progress
from uvg_ros.control.modes import (
    INITIATION,
    STANDING,
    STOPPING,
    WALKING,
    ModeMachine,
    Refusal,
    Switch,
    WalkRequest,
)
from uvg_ros.control.nmpc import NmpcProblem, NmpcSettings
from uvg_ros.control.nmpc_plan import PlanNmpc
from uvg_ros.control.plan_tracker import PlanTracker
from uvg_ros.control.stand import StandController
from uvg_ros.control.uvg import UvgSettings
from uvg_ros.errors import UvgError
from uvg_ros.gait.commands import RAMP_DEG_PER_STEP, LawBank, ramp, ramp_length
from uvg_ros.gait.rest import RestPlans, cycle_step
from uvg_ros.gait.speed_table import SpeedTable
from uvg_ros.gait.standing import TORQUE_LIMIT, holding
from uvg_ros.metrics.phases import PhaseMetrics, trajectory_phases
from uvg_ros.model import relabel
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import HIP_X
from uvg_ros.optim.transient import REST_BUCKLE_DEG
from uvg_ros.sim.controller import Controller
from uvg_ros.sim.simulator import SimConfig
from uvg_ros.sim.support import SupportSimulator
from uvg_ros.sim.trajectory import Failure, Trajectory

#: rad/s and m/s: every rate below this counts as at rest (the holding PD's decay
#: reaches it within ~1 s of a landing; far below the encoders' resolution per period).
REST_RATE = 1e-3
#: m/s: the stopping step's landing is a touchdown when the trailing foot would leave
#: the impact this slowly (``SupportSimulator.step``: it would rise 5 um).
RESTING_LIFT = 0.01
#: m: the stopping plan lands its swing foot at rest on the ground; at the plan's end
#: a foot this close is put down (the gap stays as the double-support constraint's
#: offset, below a floor's unevenness), where a foot left to come down by itself
#: would meet the ground with the legs still moving.
LANDING_GAP = 1e-3
#: s of standing kept at the end of a run that stopped (the static hold, shown).
FINAL_HOLD = 0.5
#: What tracks the transient plans: ``control.plan_tracker.PlanTracker`` (plan torques,
#: joint PD and the balance shift) or ``control.nmpc_plan.PlanNmpc``.
TRACKERS = ("pd", "nmpc")
#: m: the swing foot's height from which the NMPC takes over a plan (the PD before).
NMPC_LIFT = 0.005
#: 1/(N m)^2: the NMPC's weight on the torques' deviation from a plan's (its default
#: 0.05 lifts the stance foot within 0.02 s of taking over the initiation; 0.5 is the
#: one tried that finishes the step: docs/perf/rest_to_rest_2026-12.md).
NMPC_R = 0.5
#: s per chunk of a standing hold (progress and request times).
HOLD_CHUNK = 0.05


@dataclass
class RestWalk:
    """What ``rest_walk`` did: the trajectory (``stance`` 0: double support), the
    machine's switches, refusals and phases with their metrics, each step's (time, mean
    speed), the largest torque jump at each hand-over (N m), how it ended."""

    trajectory: Trajectory
    switches: list[Switch]
    refusals: list[Refusal]
    phases: list
    metrics: list[PhaseMetrics]
    steps: list[tuple[float, float]]
    handover_jumps: dict = field(default_factory=dict)
    failure: Failure | None = None
    final_mode: str = STANDING

    @property
    def status(self) -> str:
        return "fell" if self.failure is not None else "done"

    @property
    def final_speed(self) -> float:
        """|hip x rate| (m/s) at the last sample."""
        dq = self.trajectory.dq
        return float(abs(dq[-1, HIP_X])) if len(dq) else math.nan


def rest_walk(active: BipedModel, table: SpeedTable, plans: RestPlans, requests,
              duration: float | None = None, settings: UvgSettings | None = None,
              config: SimConfig | None = None, tracker: str = "pd") -> RestWalk:
    """Walk ``requests`` (``WalkRequest`` list) from rest (module docstring) until
    ``duration`` s, or, when the schedule ends with a stop, until at rest and held
    ``FINAL_HOLD`` s. ``config`` defaults to the simulator's with buckling watched at
    ``optim.transient.REST_BUCKLE_DEG`` (the stopping step's planned crouch).
    ``tracker``: what tracks the transient plans (``TRACKERS``)."""
    if tracker not in TRACKERS:
        raise UvgError(f"tracker must be one of {', '.join(TRACKERS)} (got {tracker!r})")
    requests = sorted(requests, key=lambda r: r.time_s)
    if not requests:
        raise UvgError("the command schedule is empty")
    end = duration if duration is not None else requests[-1].time_s + 30.0
    run = _RestRun(active, table, plans, requests, settings,
                   config or SimConfig(buckle_deg=REST_BUCKLE_DEG), tracker)
    with progress.bar("walk from rest", total=end, unit="s") as shown:
        while run.sim.failure is None and run.sim.t < end - 1e-9:
            run.deliver()
            if not run.act(end):
                break
            shown.update(min(run.sim.t, end), detail=run.machine.mode)
    return run.result()


class _RestRun:
    """The state of one ``rest_walk``: the machine, the simulator, the controllers."""

    def __init__(self, active, table, plans, requests, settings, config, tracker):
        self.active, self.table, self.plans = active, table, plans
        self.tracker = tracker
        self._nmpc_problem: NmpcProblem | None = None
        self.machine = ModeMachine(band=table.band, initiation_steps=1)
        self.sim = SupportSimulator(active, config)
        q_stand, _ = plans.initiation.rest_state(active)
        self.sim.stand(q_stand)
        self.stand = StandController(active, q_stand, plans.initiation.standing_torques,
                                     torque_limit=TORQUE_LIMIT)
        self.laws = LawBank(active, settings)
        self.stop_speed = cycle_step(active, plans.stopping.a_star, settings).speed
        self.pending = list(requests)
        self.a_now, self.a_plan, self.steps_done = plans.initiation.a_star, [], 0
        self.stop_wanted = False
        self.jumps: dict[str, float] = {}
        self.step_log: list[tuple[float, float]] = []
        self.at_rest_since: float | None = None

    def deliver(self):
        """Hand the machine the requests whose time has come."""
        while self.pending and self.pending[0].time_s <= self.sim.t + 1e-9:
            request = self.pending.pop(0)
            stopped = any(sw.to_mode == STOPPING for sw in self.machine.switches)
            if not request.is_stop and stopped:
                self.machine.refusals.append(Refusal(
                    request.time_s, request, f"{request.speed:g} m/s after a stop: a start "
                    "from the stopping posture has no plan (initiation starts from its "
                    f"own); still {self.machine.mode}"))
                continue
            if request.is_stop and self.machine.mode == WALKING:
                # the stopping plan starts on its own cycle: approach it first
                self.stop_wanted = True
                self.a_plan = _ramp_to(self.a_now, self.plans.stopping.a_star)
                continue
            if not isinstance(self.machine.command(request, self.steps_done), Refusal):
                self.stop_wanted = False  # the latest request counts

    def act(self, end: float) -> bool:
        """One stretch of the active mode; False when the run is over."""
        mode, sim = self.machine.mode, self.sim
        if mode == STANDING:
            if self.at_rest_since is not None and not self.pending and \
                    sim.t - self.at_rest_since >= FINAL_HOLD - 1e-9:
                return False
            sim.hold(min(HOLD_CHUNK, end - sim.t), self.stand, resting_lift=RESTING_LIFT)
            return True
        if mode == INITIATION:
            return self._initiation()
        if mode == WALKING:
            return self._walking()
        if not sim.double_support:
            return self._stopping_step()
        sim.hold(min(HOLD_CHUNK, end - sim.t), self.stand, resting_lift=RESTING_LIFT)
        if sim.double_support and float(np.max(np.abs(sim.state.dq))) < REST_RATE:
            self.machine.at_rest(sim.t, self.steps_done)
            self.at_rest_since = sim.t
        return True

    def _stepped(self, events) -> float | None:
        """The mean speed of the step ``events`` ended (None: no step, the run ends)."""
        strikes = [e for e in events if e.kind != "liftoff"]
        if self.sim.failure is not None or not strikes:
            return None
        self.steps_done += 1
        self.step_log.append(_step_speed(self.sim, strikes[-1]))
        return self.step_log[-1][1]

    def _initiation(self) -> bool:
        plan = self.plans.initiation
        speed = self._stepped(self.sim.step(self._tracking(plan)))
        if speed is None:
            return False
        self.a_now = plan.a_star
        self.jumps["initiation_to_uvg"] = _jump(self.sim, self.laws.controller(self.a_now))
        self._after_heelstrike(speed)
        return True

    def _walking(self) -> bool:
        if self.a_plan:
            self.a_now = self.a_plan.pop(0)
        speed = self._stepped(self.sim.step(self.laws.controller(self.a_now)))
        if speed is None:
            return False
        if self.stop_wanted and not self.a_plan and \
                abs(speed - self.stop_speed) <= self.machine.settle_tolerance * self.stop_speed:
            self.machine.command(WalkRequest(self.sim.t, None), self.steps_done)
            self.stop_wanted = False
        self._after_heelstrike(speed)
        return True

    def _after_heelstrike(self, speed: float):
        switch = self.machine.heelstrike(self.sim.t, self.steps_done - 1, speed)
        if switch is not None and switch.to_mode == WALKING:
            self.a_plan = _ramp_to(self.a_now, self.table.a_star_for(switch.target_speed))

    def _stopping_step(self) -> bool:
        sim, plan = self.sim, self.plans.stopping
        tracker = self._tracking(plan)
        self.jumps["uvg_to_stopping"] = _jump(sim, tracker)
        events = sim.step(tracker, limit=plan.period, resting_lift=RESTING_LIFT)
        if not events and sim.failure is None:
            # the plan lands at rest: the foot is down when it is within LANDING_GAP
            touched = sim.touch_down(LANDING_GAP)
            events = [touched] if touched is not None else \
                sim.step(tracker, resting_lift=RESTING_LIFT)
        if self._stepped(events) is None:
            return False
        if events[-1].kind != "touchdown":
            sim.failure = Failure("no_stop", self.steps_done, sim.t,
                                  "the stopping step's trailing foot lifted off again: "
                                  "the landing did not end at rest")
            return False
        q_land = sim.state.q
        self.stand = StandController(self.active, q_land, holding(self.active, q_land)[0],
                                     torque_limit=TORQUE_LIMIT)
        return True

    def _tracking(self, plan) -> Controller:
        """The controller tracking ``plan`` from now (``self.tracker``)."""
        if self.tracker == "pd":
            return PlanTracker(self.active, plan, self.sim.t, torque_limit=TORQUE_LIMIT)
        settings = NmpcSettings(torque_limit=TORQUE_LIMIT, clearance_active=0.0, r=NMPC_R)
        if self._nmpc_problem is None:  # compiles C once for both plans
            self._nmpc_problem = NmpcProblem(self.active, settings)
        pd = PlanTracker(self.active, plan, self.sim.t, torque_limit=TORQUE_LIMIT)
        return _SingleStanceNmpc(self.active, self.sim, pd, PlanNmpc(
            self.active, plan, self.sim.t, settings, self._nmpc_problem))

    def result(self) -> RestWalk:
        traj = self.sim.trajectory()
        phases = self.machine.close(self.sim.t, self.steps_done)
        return RestWalk(traj, self.machine.switches, self.machine.refusals, phases,
                        trajectory_phases(self.active, traj, phases), self.step_log,
                        self.jumps, self.sim.failure, self.machine.mode)


class _SingleStanceNmpc:
    """The NMPC once the swing foot is ``NMPC_LIFT`` clear of the ground: its prediction
    is single stance, so while both feet are down (an initiation's start) and while the
    rear foot creeps up (the plan lifts it 0.1 mm in its first 5 ms, which a
    prediction Ts apart cannot hold off the ground) the plan's PD tracker acts."""

    def __init__(self, active: BipedModel, sim: SupportSimulator, pd: PlanTracker,
                 nmpc: PlanNmpc):
        self.active, self.sim, self.pd, self.nmpc = active, sim, pd, nmpc
        self.period = nmpc.period
        self.height = active.fast[("events_z", 1)]
        self.W = relabel.minimal(active.n_angles)
        self.lifted = False

    def torques(self, state) -> np.ndarray:
        if not self.lifted and not self.sim.double_support:
            z = self.active.reduced_from_state(np.asarray(state.q, float),
                                               np.asarray(state.dq, float))
            z = self.W @ z if state.stance == 2 else z
            self.lifted = float(np.ravel(self.height(z)[0])[0]) >= NMPC_LIFT
        return (self.nmpc if self.lifted else self.pd).torques(state)


def _ramp_to(a_from: float, a_to: float) -> list[float]:
    if abs(a_to - a_from) < 1e-12:
        return []
    return ramp(a_from, a_to, ramp_length(a_from, a_to, 1, RAMP_DEG_PER_STEP))


def _step_speed(sim: SupportSimulator, event) -> tuple[float, float]:
    """(time, the hip's mean speed over the step that ``event`` ended)."""
    previous = [e for e in sim.events[:-1] if e.kind != "liftoff"]
    start = sim.events[-2] if len(sim.events) >= 2 else event
    t0, x0 = (previous[-1].time, previous[-1].hip_x) if previous else (start.time,
                                                                       start.hip_x)
    period = event.time - t0
    return event.time, (event.hip_x - x0) / period if period > 0 else 0.0


def _jump(sim: SupportSimulator, after) -> float:
    """Largest |torque change| (N m) at the heelstrike just walked: the torques held
    before the impact (the last sample on the old stance leg) against ``after``'s
    first, at the post-impact state."""
    rec = sim.sim.trajectory()
    before = np.flatnonzero(rec.stance != sim.stance)
    if not len(before):
        return math.nan
    first = np.asarray(after.torques(sim.state), float)
    return float(np.max(np.abs(first - rec.tau[before[-1]])))
