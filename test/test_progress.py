"""uvg_ros.progress: what long work writes on stderr, off a terminal and on one."""

from __future__ import annotations

import io
import sys
import time

import pytest

from uvg_ros import progress


class Clock:
    """A clock the test moves by hand (the ticker thread reads it too)."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


@pytest.fixture
def stream(monkeypatch):
    out = io.StringIO()
    progress.configure(quiet=False, stream=out)
    yield out
    progress.configure()


def test_a_quick_piece_of_work_stays_silent_off_a_terminal(stream):
    with progress.bar("scan", total=3, unit="slopes") as p:
        for _ in range(3):
            p.advance()
    assert stream.getvalue() == ""


def test_plain_lines_start_after_the_quiet_start_then_every_interval(stream, monkeypatch):
    clock = Clock()
    monkeypatch.setattr(progress, "_clock", clock)
    with progress.bar("walk", total=10, unit="steps", interval=5.0) as p:
        p._stop.set()  # the ticker off: this test drives the clock itself
        clock.now += 1.0
        p.advance(detail="step 1")                     # 1 s: still quiet
        clock.now += 1.5
        p.advance(detail="step 2")                     # 2.5 s: first line
        clock.now += 1.0
        p.advance()                                    # 3.5 s: within the interval
        clock.now += 5.0
        p.advance(2)                                   # 8.5 s: second line
    assert stream.getvalue().splitlines() == [
        "walk: 2/10 steps (20 %), 2.5 s, eta 10 s, step 2",
        "walk: 5/10 steps (50 %), 8.5 s, eta 8 s, step 2",
        "walk: done, 5/10 steps (50 %), 8.5 s, step 2",
    ]


def test_a_single_long_call_still_reports(stream, monkeypatch):
    """An activity blocked in one call (code generation): the ticker writes the line."""
    monkeypatch.setattr(progress, "QUIET_START", 0.2)
    with progress.activity("generating C code", interval=60.0):
        time.sleep(0.8)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2, lines
    assert lines[0].startswith("generating C code: ") and lines[0].endswith(" s")
    assert lines[1].startswith("generating C code: done, ")


def test_work_that_fails_says_it_stopped(stream, monkeypatch):
    monkeypatch.setattr(progress, "QUIET_START", 0.0)
    with pytest.raises(RuntimeError), progress.bar("topt", total=2, unit="passes") as p:
        p.advance()
        raise RuntimeError("IPOPT")
    assert stream.getvalue().splitlines()[-1].startswith("topt: 1/2 passes (50 %), ")
    assert stream.getvalue().splitlines()[-1].endswith(" (stopped)")


@pytest.mark.parametrize("how", ["configure", "environment"])
def test_quiet_writes_nothing(how, monkeypatch):
    out = io.StringIO()
    progress.configure(quiet=True if how == "configure" else None, stream=out)
    monkeypatch.setenv("UVG_ROS_QUIET", "1")
    monkeypatch.setattr(progress, "QUIET_START", 0.0)
    try:
        with progress.bar("scan", total=2) as p:
            p.advance()
            time.sleep(0.3)
            p.advance()
        assert p.done == 2
    finally:
        progress.configure()
    assert out.getvalue() == ""


def test_a_terminal_gets_a_live_line_and_no_stdout(monkeypatch, capsys):
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    out = Terminal()
    progress.configure(quiet=False, stream=out)
    try:
        with progress.bar("scan", total=4, unit="slopes") as p:
            for _ in range(4):
                p.advance(detail="ok")
    finally:
        progress.configure()
    assert "scan" in out.getvalue()
    # rich erases its live line with escape codes; the summary is the last line.
    assert "scan: done, 4/4 slopes (100 %)" in out.getvalue().rstrip().splitlines()[-1]
    assert capsys.readouterr().out == ""
    assert "rich" in sys.modules
