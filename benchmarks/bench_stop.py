"""How long ``uvg-ros benchmark`` takes to stop on SIGINT while its Dask workers are busy
(not a test).

    .venv/bin/python benchmarks/bench_stop.py [--runs 3] [--workers 2] [--signal INT]

Each run starts ``uvg-ros benchmark`` on config/biped.yaml with a fine a* grid (far more
UVG walks than run before the signal) in a session of its own, waits until its
progress lines show finished points (the workers are then busy with the next ones),
sends the signal to the whole session as a Ctrl-C at a terminal does, and measures the
time from the signal to the process's exit. Prints each run's stop time, exit code and
the command's last line, then the median and maximum. The goal: within 2 s.

Not a test: the figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FINISHED_POINTS = re.compile(r"benchmark UVG: [1-9]\d*/\d+ points")


def one_stop(out: Path, workers: int, signum: int) -> tuple[float, int, str]:
    """(seconds from the signal to the exit, exit code, last stderr line)."""
    env = {**os.environ, "UVG_ROS_QUIET": "0"}
    proc = subprocess.Popen([sys.executable, "-m", "uvg_ros.cli", "benchmark", "--params",
                             str(REPO / "config" / "biped.yaml"), "--out", str(out),
                             "--a-star-step", "0.01", "--workers", str(workers),
                             "--no-figures"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
                            env=env, start_new_session=True)
    seen = ""
    try:
        while not FINISHED_POINTS.search(seen):
            char = proc.stderr.read(1)
            if not char:
                raise SystemExit(f"bench_stop: the benchmark ended first: {seen[-500:]}")
            seen += char
        os.killpg(proc.pid, signum)
        sent = time.monotonic()
        rest = proc.stderr.read()
        code = proc.wait()
        took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    lines = [line for line in rest.splitlines() if line.strip()]
    return took, code, lines[-1] if lines else ""


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--signal", default="INT", choices=("INT", "TERM"))
    args = parser.parse_args()
    signum = signal.Signals[f"SIG{args.signal}"]
    times = []
    with tempfile.TemporaryDirectory(prefix="bench_stop_") as folder:
        for run in range(args.runs):
            took, code, last = one_stop(Path(folder) / f"run{run}", args.workers, signum)
            times.append(took)
            print(f"run {run + 1}: stopped in {took:.2f} s, exit {code}: {last}", flush=True)
    print(f"SIG{args.signal} to exit: median {statistics.median(times):.2f} s, "
          f"max {max(times):.2f} s over {len(times)} runs ({args.workers} workers)")


if __name__ == "__main__":
    main()
