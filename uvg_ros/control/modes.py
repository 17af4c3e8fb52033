"""Which controller drives the biped, from standing to walking to standing again.

An operator asks for speeds (m/s) or a stop; the biped can change what drives it only
at moments where the change is safe:

    standing --speed--> initiation --n steps--> walking --stop, at a heelstrike-->
    stopping --at rest--> standing

* ``standing``: double support, the motors hold the static posture ("stand").
* ``initiation``: from rest onto UVG's cycle ("initiation"); it hands over to UVG at
  the heelstrike that ends its last step.
* ``walking``: UVG at the a* of the commanded speed ("uvg"); a new speed changes a* at
  the next heelstrike (UVG's law is a function of the stance leg and a*, and a step's
  start is the one point where the reference gait of either a* is defined).
* ``stopping``: from the cycle to rest ("stopping"), entered at a heelstrike.

The switch follows ros2_control's controller-switching convention: one switch names
the controllers it deactivates and activates, both in the same control period, and a
request that cannot be honoured (a speed outside the design's stable band) is refused
with its reason while the active controller keeps running (strict switching). Requests
arriving while a switch is pending replace it: the latest command is the one that
counts, as an operator's last word does.

The machine knows nothing of ROS or of the simulator: the library walk and the ROS mode
manager feed it commands and gait events and act on the switches it returns, so both
follow the same rules. Phases (``Phase``) refine the modes for the metrics: walking
splits into ``change`` (from a heelstrike that changed a* until a step's speed is
within ``settle_tolerance`` of the target) and ``steady``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

from uvg_ros.errors import UvgError

STANDING, INITIATION, WALKING, STOPPING = "standing", "initiation", "walking", "stopping"
MODES = (STANDING, INITIATION, WALKING, STOPPING)
#: The controller each mode activates (ros2_control names its controllers the same way).
CONTROLLER_OF = {STANDING: "stand", INITIATION: "initiation", WALKING: "uvg",
                 STOPPING: "stopping"}
#: Phases of the metrics: the modes, with walking split in two.
CHANGE, STEADY = "change", "steady"
PHASES = (STANDING, INITIATION, CHANGE, STEADY, STOPPING)

STOP = "stop"
#: Settling: a step's mean speed within this fraction of the target (the change phase's
#: end here, ``gait.commands.steps_to_settle`` there).
SETTLE_TOLERANCE = 0.01


@dataclass(frozen=True)
class WalkRequest:
    """Walk at ``speed`` m/s (``speed`` None: stop), from sim time ``time_s`` on."""

    time_s: float
    speed: float | None

    @property
    def is_stop(self) -> bool:
        return self.speed is None

    def __str__(self) -> str:
        what = STOP if self.is_stop else f"{self.speed:g}"
        return f"{what}@{self.time_s:g}"


def parse_schedule(text: str) -> list[WalkRequest]:
    """Requests from ``"0.30@0 0.40@8 stop@16"`` (speeds in m/s or ``stop``, each at a
    sim time in s; separated by spaces or commas), sorted by time. UvgError names the
    first token that is not one, a speed that is not positive and finite, or two
    requests at one time (which one should win is not for the parser to guess)."""
    requests = []
    for token in text.replace(",", " ").split():
        what, at, when = token.partition("@")
        if not at:
            raise UvgError(f"command {token!r}: expected SPEED@TIME or stop@TIME "
                           "(m/s at sim seconds), e.g. 0.30@0")
        time_s = _number(token, when, "time")
        if not time_s >= 0:
            raise UvgError(f"command {token!r}: the time must be >= 0 s")
        if what.strip().lower() == STOP:
            requests.append(WalkRequest(time_s, None))
            continue
        speed = _number(token, what, "speed")
        if not speed > 0:
            raise UvgError(f"command {token!r}: the speed must be > 0 m/s (stop is "
                           "'stop@TIME')")
        requests.append(WalkRequest(time_s, speed))
    if not requests:
        raise UvgError("the command schedule is empty: give e.g. '0.30@0 stop@10'")
    requests.sort(key=lambda r: r.time_s)
    for before, after in itertools.pairwise(requests):
        if before.time_s == after.time_s:
            raise UvgError(f"commands {before} and {after} are at the same time")
    return requests


def _number(token: str, text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UvgError(f"command {token!r}: {what} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise UvgError(f"command {token!r}: {what} must be finite")
    return value


@dataclass(frozen=True)
class Switch:
    """One mode change: what it deactivates and activates, when and why."""

    time_s: float
    step: int
    from_mode: str
    to_mode: str
    target_speed: float
    reason: str

    @property
    def deactivate(self) -> tuple[str, ...]:
        return (CONTROLLER_OF[self.from_mode],) if self.from_mode != self.to_mode else ()

    @property
    def activate(self) -> tuple[str, ...]:
        return (CONTROLLER_OF[self.to_mode],) if self.from_mode != self.to_mode else ()


@dataclass(frozen=True)
class Refusal:
    """A request not honoured (at ``time_s``, in s or in steps, as the schedule's clock),
    and why; the active controller keeps running."""

    time_s: float
    request: WalkRequest
    reason: str


@dataclass
class Phase:
    """One phase of a run: [start, end) in sim time and steps (end None: still on)."""

    name: str
    start_s: float
    start_step: int
    target_speed: float
    end_s: float | None = None
    end_step: int | None = None

    @property
    def steps(self) -> int | None:
        return None if self.end_step is None else self.end_step - self.start_step


@dataclass
class ModeMachine:
    """The rules above. ``band`` is the design's stable speed band (m/s, inclusive);
    ``initiation_steps`` the steps initiation takes to hand over to UVG;
    ``settle_tolerance`` the relative speed error that ends a change phase."""

    band: tuple[float, float]
    initiation_steps: int = 1
    settle_tolerance: float = SETTLE_TOLERANCE
    mode: str = STANDING
    target_speed: float = 0.0
    pending: WalkRequest | None = None
    switches: list[Switch] = field(default_factory=list)
    refusals: list[Refusal] = field(default_factory=list)
    phases: list[Phase] = field(default_factory=list)
    _mode_start_step: int = 0

    def __post_init__(self):
        low, high = self.band
        if not (math.isfinite(low) and math.isfinite(high) and 0 < low <= high):
            raise UvgError(f"the speed band must be 0 < low <= high m/s (got {self.band})")
        if self.initiation_steps < 1:
            raise UvgError(f"initiation needs >= 1 step (got {self.initiation_steps})")
        if not self.phases:
            self.phases.append(Phase(STANDING, 0.0, 0, 0.0))

    # ---------------------------------------------------------------- operator side
    def command(self, request: WalkRequest, step: int) -> Switch | Refusal | None:
        """Take a request at its time. A speed outside the band is refused at once. From
        standing a speed starts initiation now (returned); otherwise the request waits
        for the next safe point (the latest replaces an earlier one), None."""
        speed = request.speed
        if speed is not None:
            low, high = self.band
            if not low <= speed <= high:
                refusal = Refusal(request.time_s, request,
                                  f"{speed:g} m/s is outside this design's stable "
                                  f"band {low:.3f}..{high:.3f} m/s; still {self.mode}"
                                  + (f" at {self.target_speed:.3f} m/s"
                                     if self.target_speed else ""))
                self.refusals.append(refusal)
                return refusal
        if self.mode == STANDING:
            if speed is None:
                return None
            return self._switch(request.time_s, step, INITIATION, speed,
                                f"commanded {speed:g} m/s from rest")
        self.pending = request
        return None

    # -------------------------------------------------------------------- gait side
    def heelstrike(self, time_s: float, step: int, step_speed: float) -> Switch | None:
        """A heelstrike ended step ``step`` (its index; ``step + 1`` steps done) whose
        mean speed was ``step_speed``; the one safe point to change controller or a*."""
        done = step + 1
        self._settle(time_s, done, step_speed)
        if self.mode == INITIATION:
            if done - self._mode_start_step < self.initiation_steps:
                return None  # a request waits for the hand-over
            request, self.pending = self.pending, None
            if request is not None and request.is_stop:
                # the state is on UVG's section here, where stopping starts from
                return self._switch(time_s, done, STOPPING, 0.0, "stop commanded")
            target = self.target_speed if request is None else request.speed
            return self._switch(time_s, done, WALKING, target, "initiation complete")
        if self.mode != WALKING or self.pending is None:
            return None  # standing and stopping honour a request once at rest
        request, self.pending = self.pending, None
        if request.is_stop:
            return self._switch(time_s, done, STOPPING, 0.0, "stop commanded")
        if request.speed == self.target_speed:
            return None
        return self._change(time_s, done, request.speed)

    def at_rest(self, time_s: float, step: int) -> Switch | None:
        """Stopping reached static double support; a waiting speed starts again."""
        if self.mode != STOPPING:
            return None
        switch = self._switch(time_s, step, STANDING, 0.0, "at rest")
        if self.pending is not None and not self.pending.is_stop:
            request, self.pending = self.pending, None
            return self._switch(time_s, step, INITIATION, request.speed,
                                f"commanded {request.speed:g} m/s from rest")
        self.pending = None
        return switch

    def close(self, time_s: float, step: int) -> list[Phase]:
        """End the open phase at the end of the run; the phases, in order."""
        last = self.phases[-1]
        if last.end_s is None:
            last.end_s, last.end_step = time_s, step
        return self.phases

    # ------------------------------------------------------------------- internals
    def _switch(self, time_s, step, to_mode, target, reason) -> Switch:
        switch = Switch(time_s, step, self.mode, to_mode, target, reason)
        self.switches.append(switch)
        self.mode, self.target_speed, self._mode_start_step = to_mode, target, step
        self._begin(to_mode if to_mode != WALKING else CHANGE, time_s, step, target)
        return switch

    def _change(self, time_s, step, speed) -> Switch:
        switch = Switch(time_s, step, WALKING, WALKING, speed,
                        f"speed {self.target_speed:g} -> {speed:g} m/s")
        self.switches.append(switch)
        self.target_speed = speed
        self._begin(CHANGE, time_s, step, speed)
        return switch

    def _settle(self, time_s, done, step_speed):
        last = self.phases[-1]
        if last.name == CHANGE and self.target_speed > 0 and \
                abs(step_speed - self.target_speed) <= self.settle_tolerance * self.target_speed:
            self._begin(STEADY, time_s, done, self.target_speed)

    def _begin(self, name, time_s, step, target):
        last = self.phases[-1]
        last.end_s, last.end_step = time_s, step
        self.phases.append(Phase(name, time_s, step, target))
