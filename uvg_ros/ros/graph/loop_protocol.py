"""The simulator's side of the control loop, without ROS: what biped_sim does on a
state it sent, a command it received, a realtime tick and a watchdog check, and what it
counts. The node (``uvg_ros.ros.nodes.biped_sim``) turns bytes into these calls and the
verdicts back into messages; the clock is injected (``clock()``: seconds on a steady
clock, ``time.monotonic`` by default), so every rule here is testable with a fake one.

Modes:

* **lockstep**: one state in flight. A command must echo the stamp of the state
  awaited; it is applied at once (the node integrates and sends the next state).
  Until the first reply the state is re-sent every ``resend_period``.
* **realtime**: the first valid command starts the tick schedule (``TickSchedule``:
  ticks at ``T0 + k P`` on the steady clock). The command answering the awaited state,
  when it arrives before the next tick, is applied at once (the next state is
  integrated while the period runs and sent at the tick). One answering an older state
  is kept as ``pending``, the newest valid command. At a tick with no state integrated
  yet, the awaited state's deadline is *missed*: the period holds the pending command
  (else the torques already held). A reply's latency is timed from its state's first
  send, a reply that comes after the next state included.

Watchdog: before the run starts (``DISCOVERY``), ``startup_timeout`` for the node's
subscribers; before the first reply, ``startup_timeout`` for it (re-sending meanwhile);
then ``command_timeout`` without a valid command (lockstep: since the later of the
state's send and the last valid command) ends the run with ``controller_timeout``.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uvg_ros.sim.session import CommandRejected, Counters, check_command

#: Phases of a run, in order.
DISCOVERY, RUNNING, ENDED = "discovery", "running", "ended"
#: Recent stamps kept: answered ones (duplicates are dropped) and sent ones (timed).
RECENT = 16


class Samples:
    """Durations (s) kept as they come; percentiles at the end (a run is <= 1e6)."""

    def __init__(self):
        self.values: list[float] = []

    def add(self, value: float):
        self.values.append(value)

    def __len__(self) -> int:
        return len(self.values)

    def percentile_us(self, q: float) -> int:
        """The ``q`` percentile in whole microseconds, -1 without samples."""
        if not self.values:
            return -1
        return int(round(1e6 * float(np.percentile(self.values, q))))

    def count_above(self, limit: float) -> int:
        return int(np.count_nonzero(np.asarray(self.values) > limit))


class TickSchedule:
    """Ticks at ``T0 + k period`` on a steady clock, ``T0`` when :meth:`start` is called.

    ``tick()`` when a tick runs: the index of the scheduled time it serves (the latest
    one not after now, never the same twice), its lateness (s, the jitter) kept in
    ``lateness``; scheduled times with no tick of their own (rcl's timer skips the
    periods it missed) count as ``overruns``."""

    def __init__(self, period: float, clock: Callable[[], float] = time.monotonic):
        self.period = period
        self.clock = clock
        self.t0 = 0.0
        self.index = 0
        self.overruns = 0
        self.lateness = Samples()

    def start(self, now: float | None = None):
        self.t0 = self.clock() if now is None else now
        self.index = 0

    def tick(self, now: float | None = None) -> int:
        now = self.clock() if now is None else now
        due = int((now - self.t0) / self.period)
        index = max(self.index + 1, due)
        self.overruns += index - self.index - 1
        self.index = index
        self.lateness.add(now - (self.t0 + index * self.period))
        return index


@dataclass(frozen=True)
class LoopSettings:
    """The protocol's parameters (biped_sim's parameters of the same names)."""

    lockstep: bool
    control_period: float     # s
    startup_timeout: float    # s
    command_timeout: float    # s
    resend_period: float      # s


@dataclass(frozen=True)
class Verdict:
    """What to do with a command: ``action`` is one of

    * ``ignore``: not running (before the first state, after the end);
    * ``duplicate``: a second answer to an answered state, dropped;
    * ``reject``: not to be applied (``reason`` says why; counted);
    * ``apply``: hold ``tau`` from the state at ``stamp`` for one period now;
    * ``pending``: realtime, an older state's answer: kept for a missed deadline.

    ``start_clock``: realtime's first command, which starts the tick schedule."""

    action: str
    tau: np.ndarray | None = None
    stamp: int = 0
    reason: str = ""
    start_clock: bool = False


@dataclass(frozen=True)
class TickVerdict:
    """A realtime tick's outcome: ``run`` False: not running, nothing to do. ``missed``:
    the awaited state's command did not come; then hold ``tau`` (None: the torques
    already held) from the awaited state ``stamp`` before the state due now goes out."""

    run: bool
    missed: bool = False
    tau: np.ndarray | None = None
    stamp: int = 0


@dataclass(frozen=True)
class WatchdogVerdict:
    """A watchdog check's outcome: ``action`` is ``none``, ``start`` (send the first
    state), ``resend`` (the awaited state again) or ``end`` (``controller_timeout``,
    ``detail`` says why)."""

    action: str
    detail: str = ""


@dataclass(frozen=True)
class RealtimeFigures:
    """The realtime counts of a run so far. The percentiles and ``late_replies`` sort
    or scan every sample of the run (~1 ms for a 1 kHz run's 6000): computed for the
    final status only (``final``), -1 in a periodic one, so that no tick is late for
    them."""

    deadlines: int
    overruns: int
    late_replies: int = -1
    jitter_p50_us: int = -1
    jitter_p99_us: int = -1
    reply_p50_us: int = -1
    reply_p99_us: int = -1


class LoopProtocol:
    """The loop's rules and counts for one run (see the module docstring). ``counters``:
    the session's (``SimSession.counters``), which this counts states, re-sends,
    rejections, duplicates, missed deadlines and overruns in."""

    def __init__(self, settings: LoopSettings, counters: Counters | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.settings = settings
        self.counters = Counters() if counters is None else counters
        self.clock = clock
        self.phase = DISCOVERY
        self.created = clock()
        self.awaiting: int | None = None  # stamp (ns) of the state waiting for its command
        self.sent_wall = 0.0              # when the awaited state was first sent
        self.last_send = 0.0              # when a state was last sent (re-sends too)
        self.first_reply = False
        self.last_valid = 0.0             # when the last valid command came
        self.answered: deque[int] = deque(maxlen=RECENT)  # recent stamps answered
        # realtime: when recent states were sent (stamp ns -> s), so that a reply that
        # comes after the next state, past its deadline, is timed too
        self.sent_at: dict[int, float] = {}
        self.pending: tuple[int, np.ndarray] | None = None  # realtime: newest valid command
        self.held_stamp = -1              # realtime: the stamp of the newest command taken
        self.integrated = False           # realtime: the next state is ready for its tick
        self.foreign_rejected = 0         # rejections of commands not from a controller
        self.deadlines = 0                # realtime: states that had a deadline
        self.reply_latency = Samples()    # s, state sent -> its command received
        self.schedule = TickSchedule(settings.control_period, clock)

    @property
    def lockstep(self) -> bool:
        return self.settings.lockstep

    @property
    def running(self) -> bool:
        return self.phase == RUNNING

    # ------------------------------------------------------------------ states
    def start(self):
        """The run starts: the first state is about to go out."""
        self.phase = RUNNING

    def state_sent(self, stamp: int):
        """A new state, ``stamp`` (ns), went out: it is the one awaited now."""
        now = self.clock()
        self.awaiting, self.sent_wall, self.last_send = stamp, now, now
        self.integrated = False
        self.counters.states_published += 1
        if not self.lockstep:
            self.sent_at[stamp] = now
            if len(self.sent_at) > RECENT:
                del self.sent_at[next(iter(self.sent_at))]

    def state_resent(self):
        self.last_send = self.clock()
        self.counters.resends += 1

    def end(self):
        self.phase = ENDED

    # ------------------------------------------------------------------ commands
    def command(self, stamp: int, names, efforts, from_controller=lambda: True) -> Verdict:
        """A command answering the state at ``stamp`` (ns) with ``efforts`` for the
        motors ``names``. ``from_controller()`` is asked only for a rejected command:
        whether its publisher is one of the run's controllers (else it also counts as
        foreign)."""
        if not self.running:
            return Verdict("ignore")
        if stamp in self.answered:
            self.counters.duplicates += 1
            return Verdict("duplicate", stamp=stamp)
        now = self.clock()
        sent = self.sent_at.pop(stamp, None)
        if sent is not None and self.first_reply:  # the first one waited for discovery
            self.reply_latency.add(now - sent)
        try:
            self._check_stamp(stamp)
            tau = check_command(names, efforts)
        except CommandRejected as err:
            self.counters.rejected += 1
            if not from_controller():
                self.foreign_rejected += 1
            return Verdict("reject", stamp=stamp, reason=str(err))
        self.last_valid = now
        self.answered.append(stamp)
        start_clock = not self.first_reply and not self.lockstep
        self.first_reply = True
        if start_clock:
            self.schedule.start(now)
        if self.lockstep:
            return Verdict("apply", tau, stamp)
        self.held_stamp = stamp
        if stamp == self.awaiting and not self.integrated:
            self.integrated = True  # integrated now, sent at the next tick
            return Verdict("apply", tau, stamp, start_clock=start_clock)
        self.pending = (stamp, tau)  # held if the awaited state's reply is late
        return Verdict("pending", tau, stamp, start_clock=start_clock)

    def _check_stamp(self, stamp: int):
        if self.lockstep and stamp != self.awaiting:
            raise CommandRejected(f"stamp {stamp} ns answers no current state "
                                  f"(waiting for {self.awaiting} ns)")
        if not self.lockstep and (self.awaiting is None or stamp > self.awaiting
                                  or stamp <= self.held_stamp):
            raise CommandRejected(f"stamp {stamp} ns is stale or unknown")

    # ------------------------------------------------------------------ realtime ticks
    def tick(self, take_queued: Callable[[], object] = lambda: None) -> TickVerdict:
        """A realtime tick. ``take_queued()`` delivers the commands already waiting (they
        come back through :meth:`command`) before a deadline is judged missed: an
        executor runs a due timer ahead of a waiting message."""
        if not self.running:
            return TickVerdict(run=False)
        self.schedule.tick()
        self.counters.overruns = self.schedule.overruns
        self.deadlines += 1  # the previous state's: the last state has none
        if not self.integrated:
            take_queued()
        missed = not self.integrated
        tau = None
        if missed:
            self.counters.missed_deadlines += 1
            tau = self.pending[1] if self.pending is not None else None
            self.integrated = True
        self.pending = None
        return TickVerdict(True, missed, tau, self.awaiting or 0)

    def realtime_figures(self) -> RealtimeFigures:
        """The realtime counts; the sorted ones only once the run has ended (none in
        lockstep)."""
        if self.phase != ENDED or self.lockstep:
            return RealtimeFigures(self.deadlines, self.schedule.overruns)
        jitter, reply = self.schedule.lateness, self.reply_latency
        return RealtimeFigures(
            self.deadlines, self.schedule.overruns,
            late_replies=reply.count_above(self.settings.control_period),
            jitter_p50_us=jitter.percentile_us(50), jitter_p99_us=jitter.percentile_us(99),
            reply_p50_us=reply.percentile_us(50), reply_p99_us=reply.percentile_us(99))

    # ------------------------------------------------------------------ watchdog
    def watchdog(self, subscribers_ready: Callable[[], bool]) -> WatchdogVerdict:
        """The periodic check; ``subscribers_ready()`` is asked during discovery only."""
        now = self.clock()
        s = self.settings
        if self.phase == DISCOVERY:
            if subscribers_ready():
                return WatchdogVerdict("start")
            if now - self.created > s.startup_timeout:
                return WatchdogVerdict("end", f"subscribers not there within "
                                              f"{s.startup_timeout:g} s")
            return WatchdogVerdict("none")
        if not self.running:
            return WatchdogVerdict("none")
        if not self.first_reply:
            if now - self.sent_wall > s.startup_timeout:
                return WatchdogVerdict("end", f"no effort command within startup_timeout "
                                              f"{s.startup_timeout:g} s")
            if now - self.last_send >= s.resend_period:
                return WatchdogVerdict("resend")
            return WatchdogVerdict("none")
        since = now - (max(self.sent_wall, self.last_valid) if self.lockstep
                       else self.last_valid)
        if since > s.command_timeout:
            return WatchdogVerdict("end", f"no valid effort command for {since:.2f} s "
                                          f"(command_timeout {s.command_timeout:g} s)")
        return WatchdogVerdict("none")
