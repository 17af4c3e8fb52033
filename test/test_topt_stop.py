"""`uvg-ros topt` stops on SIGINT and SIGTERM while IPOPT iterates: exit 130, one line
saying so, no trajectory file (IPOPT runs in C; its iteration callback reads the
request, ``optim.stop``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from design_support import DESIGN, TRAJECTORY


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_a_running_solve_and_writes_nothing(tmp_path, sig):
    out = tmp_path / "t.json"
    # the cot objective from the effort plan on N = 40: a few hundred iterations,
    # far longer than the wait below
    cmd = [sys.executable, "-m", "uvg_ros.cli", "topt", "--params", str(DESIGN),
           "--speed", "0.3", "--objective", "cot", "--guess", str(TRAJECTORY),
           "--no-uvg-check", "--passes", "40", "--no-schedule-search", "-o", str(out)]
    # its progress lines say when IPOPT runs (the suite keeps processes quiet)
    env = {**os.environ, "UVG_ROS_QUIET": "0"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, stdin=subprocess.DEVNULL, env=env)
    try:
        # the progress line that names the pass comes once IPOPT has started
        deadline = time.monotonic() + 300
        seen = ""
        while "IPOPT on N=40" not in seen and time.monotonic() < deadline:
            char = proc.stderr.read(1)
            if not char:    # the process ended
                break
            seen += char
        assert "IPOPT on N=40" in seen, seen[-500:]
        time.sleep(2.0)     # into the iterations
        assert proc.poll() is None, "the solve ended before the signal"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130
    lines = [line for line in (seen + err).replace("\r", "\n").splitlines()
             if line.startswith("uvg-ros")]
    assert lines == [f"uvg-ros topt: stopped by {sig.name}; no trajectory written to "
                     f"{out}"]
    assert not out.exists()
