"""SIGINT and SIGTERM to `uvg-ros walk` and `uvg-ros benchmark` while they compute: one
line saying so, exit 130, no KeyboardInterrupt traceback (``cli.stopping``); the
benchmark keeps every point it finished, each file whole, for ``--resume``.

Each command is signalled once its progress lines show the work under way. The bounds
are generous (a loaded 2-core machine): what is tested is that it ends, how, and what
it leaves, not how fast.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DESIGN = REPO / "config" / "biped.yaml"
#: Bound on the wait for the work to start, s (the benchmark's passive scan first).
START_BOUND = 300.0
#: Bound on the end after the signal, s: the point is that it ends.
STOP_BOUND = 60.0
#: A benchmark progress line once it has finished a UVG point (the lines come every few
#: seconds, so not every count is shown).
FINISHED_POINTS = r"benchmark UVG: [1-9]\d*/\d+ points.*\n"


def _start(argv, **popen):
    # progress lines on (the suite keeps processes quiet): they say when work runs
    env = {**os.environ, "UVG_ROS_QUIET": "0"}
    return subprocess.Popen([sys.executable, "-m", "uvg_ros.cli", *map(str, argv)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL, env=env, **popen)


def _read_until(proc, ready) -> str:
    """stderr until ``ready(text)`` holds (or the process ends)."""
    deadline = time.monotonic() + START_BOUND
    seen = ""
    while not ready(seen) and time.monotonic() < deadline:
        char = proc.stderr.read(1)
        if not char:
            break
        seen += char
    assert ready(seen), seen[-2000:]
    return seen


def _finish(proc, seen):
    try:
        out, err = proc.communicate(timeout=STOP_BOUND)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = seen + err
    return proc.returncode, out, err, [ln for ln in err.replace("\r", "\n").splitlines()
                                       if ln.startswith("uvg-ros")]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_a_walk_with_one_line_and_130(sig):
    proc = _start(["walk", "--params", DESIGN, "--steps", "100000", "--json"])
    seen = _read_until(proc, lambda text: re.search(r"walk: [1-9]\d*/100000 steps .*\n",
                                                    text))
    assert proc.poll() is None, "the walk ended before the signal"
    proc.send_signal(sig)
    code, out, err, lines = _finish(proc, seen)
    assert code == 130, err[-2000:]
    # the finished steps are kept: reported as a walk is, and the line says how many
    result = json.loads(out)
    walked = result["steps_completed"]
    assert result["status"] == "stopped" and walked >= 1
    assert result["speed_mps"] > 0 and result["cot"] > 0
    assert lines == [f"uvg-ros walk: stopped by {sig.name} after {walked} steps; the "
                     "results above are of those"], err[-2000:]
    assert "Traceback" not in err


def test_ctrl_c_stops_a_benchmark_and_keeps_its_finished_points(tmp_path):
    out = tmp_path / "bench"
    points = out / "points"
    # a fine a* grid: over a hundred UVG walks, far more than run before the signal;
    # its own session, so that the signal reaches the Dask workers too, as a Ctrl-C at
    # a terminal does
    proc = _start(["benchmark", "--params", DESIGN, "--out", out, "--a-star-step", "0.01",
                   "--workers", "2", "--no-figures"], start_new_session=True)
    try:
        seen = _read_until(proc, lambda text: re.search(FINISHED_POINTS, text))
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
    code, _, err, lines = _finish(proc, seen)
    assert code == 130, err[-2000:]
    assert "Traceback" not in err
    assert len(lines) == 1, err[-2000:]
    kept = re.fullmatch(rf"uvg-ros benchmark: stopped by SIGINT; (\d+) finished points "
                        rf"kept in {re.escape(str(points))} \(--resume goes on from them\)",
                        lines[0])
    assert kept, lines
    files = sorted(points.glob("*.json"))
    assert len(files) == int(kept.group(1)) >= 1
    for path in files:  # each whole: --resume reads it
        row = json.loads(path.read_text())
        assert row["status"] and "a_star_deg" in row
    assert not list(points.glob("*.tmp*")), "a half-written point file was left"


def test_a_signal_inside_ipopt_asks_it_to_stop_and_raises_once_python_runs_again():
    """A signal that comes while CasADi's code is on the stack (IPOPT's iteration
    callback, where CasADi would swallow an exception) only asks IPOPT to stop
    (optim.stop); the short re-check timer raises Stopped once Python runs outside
    CasADi again."""
    from uvg_ros.cli import stopping
    from uvg_ros.optim.stop import clear_stop, stop_requested

    # a frame that CasADi's code is running, as IPOPT's callback's caller would be
    inside = compile("handler(signal.SIGINT, sys._getframe())",
                     f"{stopping._CASADI}/casadi.py", "exec")
    clear_stop()
    try:
        with stopping.on_signals():
            try:
                exec(inside, {"handler": stopping._on_signal, "signal": signal, "sys": sys})
            except stopping.Stopped:  # a KeyboardInterrupt: would end the session
                pytest.fail("raised inside CasADi, where CasADi would swallow it")
            assert stop_requested()  # asked, not raised
            with pytest.raises(stopping.Stopped) as stopped:
                deadline = time.monotonic() + STOP_BOUND
                while time.monotonic() < deadline:  # Python outside CasADi: the timer
                    time.sleep(0.001)
            assert stopped.value.signal == signal.SIGINT
            assert str(stopped.value) == "stopped by SIGINT"
    finally:
        clear_stop()
