"""The simulator's loop protocol (``uvg_ros.ros.graph.loop_protocol``) as claims, on a
fake clock: what a command, a tick and a watchdog check do in lockstep and realtime,
and what each counts. No ROS, no timing: the clock moves only when a test moves it."""

from __future__ import annotations

import numpy as np
import pytest

from uvg_ros.model.names import MOTOR_NAMES
from uvg_ros.ros.graph.loop_protocol import (
    DISCOVERY,
    ENDED,
    RUNNING,
    LoopProtocol,
    LoopSettings,
    Samples,
    TickSchedule,
)

P = 0.001            # control period, s
MS = 1_000_000       # ns
TAU = [0.5, -0.25, 1.0, 2.0]


class FakeClock:
    def __init__(self, now: float = 100.0):
        self.now = now

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float):
        self.now += seconds


def protocol(lockstep: bool, clock: FakeClock) -> LoopProtocol:
    return LoopProtocol(LoopSettings(lockstep=lockstep, control_period=P, startup_timeout=5.0,
                                     command_timeout=1.0, resend_period=0.1), clock=clock)


def running(lockstep: bool, clock: FakeClock, stamp: int = 0) -> LoopProtocol:
    loop = protocol(lockstep, clock)
    loop.start()
    loop.state_sent(stamp)
    return loop


def answer(loop: LoopProtocol, stamp: int, tau=TAU, names=MOTOR_NAMES, foreign=False):
    return loop.command(stamp, list(names), list(tau), lambda: not foreign)


# --------------------------------------------------------------------------- lockstep
def test_lockstep_applies_the_command_that_echoes_the_awaited_stamp():
    loop = running(True, FakeClock(), stamp=5 * MS)
    verdict = answer(loop, 5 * MS)
    assert verdict.action == "apply" and verdict.stamp == 5 * MS
    assert np.array_equal(verdict.tau, TAU) and not verdict.start_clock
    assert loop.first_reply and loop.counters.rejected == 0


def test_lockstep_rejects_another_stamp_and_counts_it_foreign_when_so():
    loop = running(True, FakeClock(), stamp=5 * MS)
    verdict = answer(loop, 4 * MS)
    assert verdict.action == "reject" and "answers no current state" in verdict.reason
    assert (loop.counters.rejected, loop.foreign_rejected) == (1, 0)
    assert answer(loop, 6 * MS, foreign=True).action == "reject"
    assert (loop.counters.rejected, loop.foreign_rejected) == (2, 1)
    assert not loop.first_reply  # nothing valid came


@pytest.mark.parametrize(("names", "tau", "why"), [
    (MOTOR_NAMES[:3], TAU[:3], "need 4 names"),
    (list(reversed(MOTOR_NAMES[1:])) + ["elbow"], TAU, "are not"),
    (MOTOR_NAMES, [0.0, float("nan"), 0.0, 0.0], "non-finite"),
])
def test_a_malformed_command_is_rejected_never_applied(names, tau, why):
    loop = running(True, FakeClock(), stamp=MS)
    verdict = answer(loop, MS, tau=tau, names=names)
    assert verdict.action == "reject" and why in verdict.reason and verdict.tau is None
    assert loop.counters.rejected == 1


def test_a_second_answer_to_an_answered_state_is_a_dropped_duplicate():
    loop = running(True, FakeClock(), stamp=MS)
    assert answer(loop, MS).action == "apply"
    assert answer(loop, MS).action == "duplicate"
    assert loop.counters.duplicates == 1 and loop.counters.rejected == 0


def test_commands_before_the_start_and_after_the_end_are_ignored():
    clock = FakeClock()
    loop = protocol(True, clock)
    assert answer(loop, 0).action == "ignore"
    loop.start()
    loop.state_sent(0)
    loop.end()
    assert loop.phase == ENDED and answer(loop, 0).action == "ignore"
    assert loop.counters.rejected == loop.counters.duplicates == 0


def test_state_sent_counts_first_sends_and_resends_apart():
    clock = FakeClock()
    loop = running(True, clock)
    clock.advance(0.2)
    loop.state_resent()
    assert (loop.counters.states_published, loop.counters.resends) == (1, 1)
    assert loop.last_send == clock.now and loop.sent_wall == clock.now - 0.2


# --------------------------------------------------------------------------- watchdog
def test_discovery_starts_when_the_subscribers_are_there_and_times_out_otherwise():
    clock = FakeClock()
    loop = protocol(True, clock)
    assert loop.phase == DISCOVERY
    assert loop.watchdog(lambda: False).action == "none"
    assert loop.watchdog(lambda: True).action == "start"
    clock.advance(5.01)
    verdict = loop.watchdog(lambda: False)
    assert verdict.action == "end" and verdict.detail == "subscribers not there within 5 s"


def test_the_first_state_is_resent_every_resend_period_until_the_startup_timeout():
    clock = FakeClock()
    loop = running(True, clock)
    clock.advance(0.06)
    assert loop.watchdog(lambda: True).action == "none"
    clock.advance(0.06)
    assert loop.watchdog(lambda: True).action == "resend"
    loop.state_resent()
    clock.advance(0.06)
    assert loop.watchdog(lambda: True).action == "none"  # counted from the re-send
    clock.advance(5.0)
    verdict = loop.watchdog(lambda: True)
    assert verdict.action == "end" and "no effort command within startup_timeout 5 s" \
        in verdict.detail


def test_lockstep_times_out_from_the_later_of_the_send_and_the_last_command():
    clock = FakeClock()
    loop = running(True, clock, stamp=0)
    answer(loop, 0)
    clock.advance(0.5)
    loop.state_sent(MS)  # sent 0.5 s after the last valid command
    clock.advance(0.9)
    assert loop.watchdog(lambda: True).action == "none"  # 0.9 s since the send
    clock.advance(0.2)
    verdict = loop.watchdog(lambda: True)
    assert verdict.action == "end" and verdict.detail == \
        "no valid effort command for 1.10 s (command_timeout 1 s)"


def test_realtime_times_out_from_the_last_valid_command_alone():
    clock = FakeClock()
    loop = running(False, clock, stamp=0)
    answer(loop, 0)
    clock.advance(0.6)
    loop.state_sent(MS)  # ticks go on without commands
    clock.advance(0.5)
    assert loop.watchdog(lambda: True).action == "end"


# --------------------------------------------------------------------------- realtime
def second_state_sent(clock: FakeClock) -> LoopProtocol:
    """A realtime run whose first state was answered and whose first tick sent the
    second state, stamped MS."""
    loop = running(False, clock, stamp=0)
    answer(loop, 0)
    clock.advance(P)
    loop.tick()
    loop.state_sent(MS)
    return loop


def test_realtimes_first_command_starts_the_clock_and_is_integrated_for_the_tick():
    clock = FakeClock()
    loop = running(False, clock, stamp=0)
    clock.advance(0.003)  # the first reply waited for discovery: not timed
    verdict = answer(loop, 0)
    assert verdict.action == "apply" and verdict.start_clock
    assert loop.schedule.t0 == clock.now and len(loop.reply_latency) == 0
    clock.advance(P)
    tick = loop.tick()
    assert tick.run and not tick.missed and loop.counters.missed_deadlines == 0
    assert loop.deadlines == 1


def test_a_tick_without_the_awaited_command_is_a_miss_holding_the_newest_older_one():
    clock = FakeClock()
    loop = second_state_sent(clock)
    clock.advance(P)
    loop.tick()             # state MS's command did not come: a miss, the held torques
    loop.state_sent(2 * MS)
    assert loop.counters.missed_deadlines == 1
    late = answer(loop, MS, tau=[1.0, 1.0, 1.0, 1.0])  # state MS's, late
    assert late.action == "pending" and not late.start_clock
    assert loop.reply_latency.values == pytest.approx([P])  # timed from its own send
    clock.advance(P)
    tick = loop.tick()
    assert tick.missed and tick.stamp == 2 * MS
    assert np.array_equal(tick.tau, [1.0, 1.0, 1.0, 1.0])
    assert loop.pending is None and loop.counters.missed_deadlines == 2


def test_a_miss_with_no_newer_command_holds_the_torques_already_held():
    clock = FakeClock()
    loop = second_state_sent(clock)
    clock.advance(P)
    tick = loop.tick()
    assert tick.missed and tick.tau is None and tick.stamp == MS


def test_a_command_already_queued_at_the_tick_is_taken_before_a_miss_is_judged():
    clock = FakeClock()
    loop = second_state_sent(clock)
    clock.advance(P)
    taken = []
    tick = loop.tick(lambda: taken.append(answer(loop, MS)))
    assert [v.action for v in taken] == ["apply"] and not tick.missed
    assert loop.counters.missed_deadlines == 0


def test_realtime_rejects_a_stale_stamp_and_one_of_no_state_sent():
    clock = FakeClock()
    loop = second_state_sent(clock)
    assert answer(loop, 2 * MS).action == "reject"  # no such state yet
    assert answer(loop, MS).action == "apply"
    loop.state_sent(2 * MS)
    verdict = answer(loop, 500_000)  # older than the newest taken
    assert verdict.action == "reject" and "stale or unknown" in verdict.reason
    assert loop.counters.rejected == 2


def test_the_sorted_realtime_figures_come_once_the_run_has_ended():
    clock = FakeClock()
    loop = running(False, clock, stamp=0)
    answer(loop, 0)
    for k in range(1, 4):
        clock.advance(P * 1.25 if k == 2 else P)
        loop.tick()
        loop.state_sent(k * MS)
        clock.advance(P * (0.5, 0.9, 1.5)[k - 1])  # replies 0.5, 0.9, 1.5 periods late
        answer(loop, k * MS)
    during = loop.realtime_figures()
    assert (during.deadlines, during.late_replies, during.reply_p50_us) == (3, -1, -1)
    loop.end()
    final = loop.realtime_figures()
    assert final.deadlines == 3 and final.late_replies == 1  # the 1.5 periods
    assert final.reply_p50_us == 900 and final.reply_p99_us == 1488


def test_lockstep_has_no_realtime_figures():
    loop = running(True, FakeClock())
    loop.end()
    figures = loop.realtime_figures()
    assert (figures.deadlines, figures.late_replies, figures.jitter_p50_us) == (0, -1, -1)


# --------------------------------------------------------------------------- pieces
def test_tick_schedule_counts_skipped_periods_and_lateness():
    schedule = TickSchedule(0.01, FakeClock(100.0))
    schedule.start()
    assert schedule.tick(now=100.0102) == 1             # 0.2 ms late
    assert schedule.tick(now=100.0201) == 2
    assert schedule.tick(now=100.0503) == 5             # ticks 3 and 4 never ran
    assert schedule.tick(now=100.0599) == 6             # a hair early: still the next
    assert schedule.overruns == 2
    assert np.allclose(schedule.lateness.values, [2e-4, 1e-4, 3e-4, -1e-4], atol=1e-9)
    assert schedule.lateness.percentile_us(50) == 150


def test_samples_percentiles_and_counts():
    samples = Samples()
    assert samples.percentile_us(50) == -1 and samples.count_above(0.0) == 0
    for value in (4e-4, 6e-4, 1.2e-3):
        samples.add(value)
    assert samples.percentile_us(50) == 600 and samples.count_above(1e-3) == 1


def test_the_phases_go_discovery_running_ended():
    loop = protocol(False, FakeClock())
    assert (loop.phase, loop.running) == (DISCOVERY, False)
    loop.start()
    assert (loop.phase, loop.running) == (RUNNING, True)
    assert loop.tick().run and not protocol(False, FakeClock()).tick().run
    loop.end()
    assert not loop.tick().run
