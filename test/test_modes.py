"""The mode machine's rules: standing -> initiation -> walking -> stopping -> standing,
switches only at safe points, requests outside the band refused while walking on."""

import pytest

from uvg_ros.control.modes import (
    CHANGE,
    INITIATION,
    STANDING,
    STEADY,
    STOPPING,
    WALKING,
    ModeMachine,
    Refusal,
    WalkRequest,
    parse_schedule,
)
from uvg_ros.errors import UvgError

BAND = (0.2, 0.45)


def test_schedule_parses_speeds_and_stop_in_time_order():
    got = parse_schedule("0.40@8, stop@16 0.30@0")
    assert got == [WalkRequest(0.0, 0.30), WalkRequest(8.0, 0.40), WalkRequest(16.0, None)]
    assert [str(r) for r in got] == ["0.3@0", "0.4@8", "stop@16"]


@pytest.mark.parametrize("text, named", [
    ("0.3", "'0.3'"), ("fast@1", "'fast'"), ("0.3@soon", "'soon'"), ("-0.3@0", "> 0"),
    ("0.3@-1", ">= 0"), ("nan@0", "finite"), ("", "empty"), ("0.3@2 0.4@2", "same time"),
])
def test_schedule_errors_name_the_token(text, named):
    with pytest.raises(UvgError, match=named):
        parse_schedule(text)


def run(machine, speeds, start_step=0, t0=1.0, period=0.5):
    """Feed heelstrikes of the given step speeds; the switches they return."""
    out = []
    for i, v in enumerate(speeds):
        step = start_step + i
        out.append(machine.heelstrike(t0 + period * (i + 1), step, v))
    return out


def test_rest_to_rest_visits_every_mode_once_in_order():
    m = ModeMachine(BAND, initiation_steps=2)
    start = m.command(WalkRequest(0.5, 0.30), step=0)
    assert (start.from_mode, start.to_mode) == (STANDING, INITIATION)
    assert start.deactivate == ("stand",) and start.activate == ("initiation",)
    # initiation runs its two steps; the hand-over is at the heelstrike ending step 1
    first = run(m, [0.1, 0.2])
    assert first[0] is None and first[1].to_mode == WALKING and first[1].step == 2
    assert first[1].activate == ("uvg",) and first[1].deactivate == ("initiation",)
    run(m, [0.29, 0.2999], start_step=2)  # within 1 %: steady from the second
    assert m.command(WalkRequest(4.0, None), step=4) is None  # waits for a heelstrike
    assert m.mode == WALKING
    stop = m.heelstrike(4.2, 4, 0.30)
    assert (stop.from_mode, stop.to_mode) == (WALKING, STOPPING)
    rest = m.at_rest(5.0, 7)
    assert (rest.from_mode, rest.to_mode) == (STOPPING, STANDING)
    phases = m.close(6.0, 7)
    assert [p.name for p in phases] == [STANDING, INITIATION, CHANGE, STEADY, STOPPING,
                                        STANDING]
    assert [p.steps for p in phases] == [0, 2, 2, 1, 2, 0]
    assert [s.to_mode for s in m.switches] == [INITIATION, WALKING, STOPPING, STANDING]
    # phases tile the run: each starts where the last ended
    for before, after in zip(phases, phases[1:], strict=False):
        assert (before.end_s, before.end_step) == (after.start_s, after.start_step)


def test_speed_change_waits_for_heelstrike_and_latest_request_wins():
    m = ModeMachine(BAND, initiation_steps=1)
    m.command(WalkRequest(0.0, 0.30), 0)
    run(m, [0.2, 0.30])  # hand-over, then steady
    assert m.command(WalkRequest(3.0, 0.35), 2) is None
    assert m.command(WalkRequest(3.1, 0.40), 2) is None
    assert m.target_speed == 0.30  # nothing changes between heelstrikes
    change = m.heelstrike(3.5, 2, 0.30)
    assert change.from_mode == change.to_mode == WALKING
    assert change.target_speed == 0.40 and change.activate == () and change.deactivate == ()
    assert m.phases[-1].name == CHANGE
    run(m, [0.39, 0.397], start_step=3)  # 2.5 % off, then 0.75 %: settles on the second
    assert m.phases[-1].name == STEADY and m.phases[-1].start_step == 5


def test_speed_outside_band_is_refused_and_walking_goes_on():
    m = ModeMachine(BAND, initiation_steps=1)
    m.command(WalkRequest(0.0, 0.30), 0)
    run(m, [0.3])
    refusal = m.command(WalkRequest(2.0, 0.9), 1)
    assert isinstance(refusal, Refusal)
    assert "0.9 m/s is outside" in refusal.reason and "0.200..0.450" in refusal.reason
    assert "still walking at 0.300" in refusal.reason
    assert m.heelstrike(2.5, 1, 0.3) is None and m.mode == WALKING and m.target_speed == 0.3
    # the band is inclusive: its edges are walkable
    assert not isinstance(m.command(WalkRequest(3.0, 0.45), 2), Refusal)
    assert not isinstance(m.command(WalkRequest(3.1, 0.2), 2), Refusal)


def test_refused_from_rest_stays_standing():
    m = ModeMachine(BAND)
    assert isinstance(m.command(WalkRequest(0.0, 0.1), 0), Refusal)
    assert m.mode == STANDING and m.switches == []


def test_stop_during_initiation_stops_at_hand_over():
    m = ModeMachine(BAND, initiation_steps=2)
    m.command(WalkRequest(0.0, 0.30), 0)
    m.command(WalkRequest(0.6, None), 0)
    assert run(m, [0.1])[0] is None and m.mode == INITIATION
    assert m.heelstrike(2.0, 1, 0.2).to_mode == STOPPING


def test_speed_during_stopping_starts_again_once_at_rest():
    m = ModeMachine(BAND, initiation_steps=1)
    m.command(WalkRequest(0.0, 0.30), 0)
    run(m, [0.3])
    m.command(WalkRequest(1.6, None), 1)
    m.heelstrike(2.0, 1, 0.3)
    m.command(WalkRequest(2.2, 0.25), 2)
    assert m.heelstrike(2.5, 2, 0.1) is None and m.mode == STOPPING
    again = m.at_rest(3.0, 3)
    assert (again.from_mode, again.to_mode, again.target_speed) == (STANDING, INITIATION, 0.25)
    assert m.at_rest(3.1, 3) is None  # only stopping ends at rest


@pytest.mark.parametrize("band, steps", [((0.0, 0.4), 1), ((0.4, 0.2), 1), ((0.2, 0.4), 0)])
def test_bad_machine_settings_are_refused(band, steps):
    with pytest.raises(UvgError):
        ModeMachine(band, initiation_steps=steps)
