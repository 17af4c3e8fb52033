"""``uvg-ros run``'s progress during the walk (``uvg_ros.progress``): steps done of those
requested, from the heelstrikes and the /sim_status the launcher's listener hears; on
stderr only, so ``--json`` stdout stays one object; ``--quiet`` silences it."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from uvg_ros import progress
from uvg_ros.ros import rosenv
from uvg_ros.ros.launch.launcher import Launch
from uvg_ros.ros.run_description import describe_run

REPO = Path(__file__).resolve().parents[1]
#: Bound on one run, its start-up included (code generation is cached), s.
BOUND = 300.0


def _status(status: str, steps: int, sim_time: float, started: bool = True):
    from uvg_ros_msgs.msg import SimStatus

    return SimStatus(status=status, steps_completed=steps, sim_time=sim_time,
                     run_started=started)


def seconds_between(line: str, head: str, tail: str) -> float:
    """The wall seconds of a progress line ``<head><s> s<tail>``, checking both ends."""
    assert line.startswith(head) and line.endswith(tail), line
    return float(line[len(head):len(line) - len(tail)].removesuffix(" s"))


def test_the_walk_reports_steps_done_of_those_requested(monkeypatch, tmp_path):
    out = io.StringIO()
    monkeypatch.setattr(progress, "QUIET_START", 0.0)  # a line at the first update
    progress.configure(quiet=False, stream=out)
    try:
        launch = Launch(describe_run(REPO / "config" / "uvg.yaml", steps=4,
                                     bag=tmp_path / "bag"), 0, 60.0)
        launch.status = _status("running", 0, 0.0, started=False)  # still starting up
        launch.report_walk()
        assert out.getvalue() == ""
        launch.status = _status("running", 0, 0.1)
        launch.report_walk()
        launch.heelstrikes = 2  # heelstrikes heard before the next status
        launch.report_walk()
        assert launch.walk.done == 2
        launch.status = _status("done", 4, 3.2)
        launch._end_walk()
    finally:
        progress.configure()
    lines = out.getvalue().splitlines()
    # The first update, then the 5 s interval holds lines back until the end.
    assert len(lines) == 2, lines
    assert seconds_between(lines[0], "uvg-ros run: 0/4 steps (0 %), ",
                           ", 0.10 s simulated") >= 0
    assert seconds_between(lines[1], "uvg-ros run: done, 4/4 steps (100 %), ",
                           ", 3.20 s simulated, done") >= 0


def test_quiet_shows_nothing(monkeypatch, tmp_path):
    out = io.StringIO()
    monkeypatch.setattr(progress, "QUIET_START", 0.0)
    progress.configure(quiet=True, stream=out)
    try:
        launch = Launch(describe_run(REPO / "config" / "uvg.yaml", steps=4,
                                     bag=tmp_path / "bag"), 0, 60.0)
        launch.status = _status("running", 1, 0.8)
        launch.report_walk()
        launch._end_walk()
    finally:
        progress.configure()
    assert out.getvalue() == ""


@pytest.mark.parametrize("quiet", [False, True])
def test_progress_leaves_the_json_alone(tmp_path, domain_id, quiet):
    """A real run, progress on (UVG_ROS_QUIET=0): stdout is the one JSON object, stderr
    holds progress lines only (none when the walk took less than the 2 s before the
    first plain line); with --quiet, stderr is empty."""
    env = rosenv.ros_environment(domain_id=domain_id)
    env["UVG_ROS_QUIET"] = "0"
    cmd = [sys.executable, "-m", "uvg_ros.cli", "run", "--params",
           str(REPO / "config" / "uvg.yaml"), "--steps", "3", "--bag",
           str(tmp_path / "run"), "--json", *(["--quiet"] if quiet else [])]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=BOUND,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads(done.stdout)
    assert summary["status"] == "done" and done.stdout.count("\n") == 1
    lines = done.stderr.splitlines()
    if quiet:
        assert lines == []
    else:
        assert all(ln.removeprefix("uvg-ros run: ").removeprefix("done, ")[:10] in
                   {f"{k}/3 steps " for k in range(4)} for ln in lines), lines
        if lines:
            assert lines[-1].startswith("uvg-ros run: done, 3/3 steps (100 %), ")
