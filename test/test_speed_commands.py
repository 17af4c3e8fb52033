"""Speed commands under UVG: the design's speed table, its cache, refusals outside the
band, and a speed change at a heelstrike that settles on the new cycle.

The table here is made over a small window (-1.2 .. -0.2 deg, 3 points) to keep the
test short; benchmarks/speed_changes.py runs the whole band and the 20-change grid.
"""

from __future__ import annotations

import math
from dataclasses import replace

import design_support
import pytest

from uvg_ros.control.uvg import UvgSettings
from uvg_ros.errors import UvgError
from uvg_ros.gait import speed_table as speed_table_mod
from uvg_ros.gait.commands import (
    LawBank,
    commanded_walk,
    ramp,
    speed_change_grid,
    steps_to_settle,
    uvg_cycle,
)
from uvg_ros.gait.speed_table import design_key, speed_table
from uvg_ros.model.equations import BipedModel

design, model = design_support.design, design_support.model

WINDOW = {"window_deg": (-1.2, -0.2), "step_deg": 0.25, "points": 3}
#: config/uvg.yaml's torso damping: the runs' closed loop.
SETTINGS = UvgSettings(torso_damping=1.0)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """A design cache of this module's own: the table is made here, then read back."""
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def table(model, cache):
    mp = pytest.MonkeyPatch()
    mp.setenv("UVG_ROS_CACHE", str(cache))
    yield speed_table(model, SETTINGS, **WINDOW)
    mp.undo()


@pytest.fixture(scope="module")
def laws(model):
    return LawBank(model, SETTINGS)


def test_table_holds_the_closed_loop_speed(model, table):
    """Its points span the passive stable range inside the margin, speeds increase,
    and a point's speed is UVG's own cycle's at that a* (made again here)."""
    assert len(table.a_star) == 3
    upper = math.degrees(table.passive_range[1])
    # the design's upper end: -0.362 deg (config/biped.yaml's notes), the gait vanishes
    assert upper == pytest.approx(-0.362, abs=0.01)
    assert math.degrees(table.a_star[0]) == pytest.approx(
        upper - speed_table_mod.EDGE_MARGIN_DEG, abs=1e-9)
    assert all(b > a for a, b in zip(table.speed, table.speed[1:], strict=False))
    middle = uvg_cycle(model, table.a_star[1], SETTINGS)
    assert table.speed[1] == pytest.approx(middle.speed, rel=1e-6)
    # interpolation: a table point maps back onto its own a*
    assert table.a_star_for(table.speed[1]) == pytest.approx(table.a_star[1], rel=1e-12)


def test_table_is_kept_per_design(design, model, table, monkeypatch, cache):
    """A second call reads the stored table (make_table is not called); another design
    (a heavier torso) has another key and makes its own."""
    def refuse(*args, **kwargs):
        raise AssertionError("the table was made again")

    monkeypatch.setattr(speed_table_mod, "make_table", refuse)
    monkeypatch.setenv("UVG_ROS_CACHE", str(cache))
    assert speed_table(model, SETTINGS, **WINDOW) == table
    heavier = replace(design, torso=replace(design.torso, mass=design.torso.mass + 1.0))
    other = BipedModel(heavier)
    assert design_key(other) != design_key(model)
    with pytest.raises(AssertionError, match="made again"):
        speed_table(other, SETTINGS, **WINDOW)


def test_speed_outside_the_band_is_refused(table):
    lo, hi = table.band
    for speed in (hi + 0.05, lo - 0.05):
        with pytest.raises(UvgError, match=r"outside the stable band .* m/s \(a\*"):
            table.a_star_for(speed)
    with pytest.raises(UvgError, match="finite"):
        table.a_star_for(math.nan)


def test_refused_command_keeps_walking(model, table, laws):
    """A command above the band is refused with its reason and the walk goes on at the
    a* it had."""
    start = uvg_cycle(model, table.a_star[1], SETTINGS)
    walked = commanded_walk(model, table, start.initial, start.a_star,
                            [(1, table.band[1] + 0.1)], 4, clock="step", laws=laws)
    assert walked.failure is None and len(walked.steps) == 4
    assert [r.request.speed for r in walked.refused] == [table.band[1] + 0.1]
    assert "outside the stable band" in walked.refused[0].reason
    assert all(s.a_star == start.a_star for s in walked.steps)


def test_ramp_ends_on_the_target():
    values = ramp(math.radians(-0.5), math.radians(-0.8), 3)
    assert [round(math.degrees(v), 4) for v in values] == [-0.6, -0.7, -0.8]
    with pytest.raises(UvgError):
        ramp(0.0, 0.1, 0)


def test_steps_to_settle_counts_the_last_step_outside():
    assert steps_to_settle([1.0, 1.005, 0.995], 1.0) == 0
    assert steps_to_settle([0.8, 0.98, 1.0, 0.995], 1.0) == 2
    assert steps_to_settle([1.0, 1.0, 0.98], 1.0) is None


def test_speed_change_settles_on_the_new_cycle(model, table, laws):
    """Slowest to fastest of the table and back, ramped at the default rate (0.25 deg
    per step, 3 steps here): no fall, the walk
    ends within 1 % of the new cycle's own speed (which differs from the old by > 20 %),
    and it settles within 15 steps (measured: 7 and 9 between 0.30 and 0.40 m/s)."""
    lo, hi = table.band
    rows = speed_change_grid(model, table, [lo, hi], steps_after=30,
                             laws=laws)
    assert [(r.v_from, r.v_to) for r in rows] == [(lo, hi), (hi, lo)]
    for row in rows:
        assert row.failure is None
        assert row.settle_steps is not None and 3 <= row.settle_steps <= 15
    assert rows[0].cycle_speed > 1.2 * rows[1].cycle_speed


def test_command_in_seconds_takes_effect_at_the_next_heelstrike(model, table, laws):
    """A command at 1.0 s of simulated time changes a* from the first step that starts
    at or after 1.0 s (steps start at heelstrikes), not before."""
    start = uvg_cycle(model, table.a_star[0], SETTINGS)
    walked = commanded_walk(model, table, start.initial, start.a_star,
                            [(1.0, table.speed[1])], 4, laws=laws)
    assert walked.failure is None
    starts = [0.0] + [s.time for s in walked.steps[:-1]]
    for began, record in zip(starts, walked.steps, strict=True):
        changed = record.a_star != start.a_star
        assert changed == (began >= 1.0)
        assert record.commanded == (table.speed[1] if began >= 1.0 else table.speed[0])
    assert any(began >= 1.0 for began in starts) and starts[1] < 1.0


def test_a_stop_is_refused_by_the_speed_walk(model, table, laws):
    start = uvg_cycle(model, table.a_star[0], SETTINGS)
    with pytest.raises(UvgError, match="stopping mode"):
        commanded_walk(model, table, start.initial, start.a_star, [(1.0, None)], 2,
                       laws=laws)
