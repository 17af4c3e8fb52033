"""Progress of the long library calls and the CLI's --quiet (uvg_ros.progress)."""

from __future__ import annotations

import io
import math
import re

import pytest
from physics_support import COMPASS_SLOPE, compass_model

from uvg_ros import progress
from uvg_ros.cli.main import main
from uvg_ros.gait.passive import find_passive_gait
from uvg_ros.gait.slope_scan import scan
from uvg_ros.gait.walk import walk


@pytest.fixture
def shown(monkeypatch):
    """Progress on, from the first update, into a string."""
    out = io.StringIO()
    monkeypatch.setattr(progress, "QUIET_START", 0.0)
    progress.configure(quiet=False, stream=out)
    yield out
    progress.configure()


def test_a_walk_reports_each_step_and_its_end(shown):
    gait = find_passive_gait(compass_model(), COMPASS_SLOPE)
    q, dq = gait.model.state_from_reduced(gait.z, 1)
    shown.truncate(0)
    traj = walk(gait.model, None, (q, dq, 1), 3, gait.slope)
    lines = shown.getvalue().splitlines()
    assert traj.steps_completed == 3
    # One line at the first update or tick, then the 5 s interval holds them back.
    assert len(lines) == 2 and re.match(r"walk: [0-3]/3 steps \(\d+ %\), ", lines[0])
    assert lines[-1].startswith("walk: done, 3/3 steps (100 %), ")
    assert lines[-1].endswith(f"{traj.steps[-1].time:.2f} s simulated")


def test_a_scan_reports_each_slope(shown):
    model = compass_model()
    slopes = [math.radians(d) for d in (-3.1, -3.0, -2.9)]
    result = scan(model, slopes, start=COMPASS_SLOPE)
    last = shown.getvalue().splitlines()[-1]
    assert sum(p.gait is not None for p in result.points) == 3
    assert last.startswith("passive scan: done, 3/3 slopes (100 %), ")
    assert last.endswith("deg: gait")


def test_quiet_on_the_command_line_silences_progress(monkeypatch, capsys):
    monkeypatch.delenv("UVG_ROS_QUIET", raising=False)
    progress.configure()
    assert not progress.quiet()
    try:
        code = main(["passive", "--params", "config/compass_gait.yaml", "--slope", "-3",
                     "--quiet", "--json"])
        assert code == 0
        assert progress.quiet()
    finally:
        progress.configure()
    assert capsys.readouterr().err == ""
