"""Ctrl-C (SIGINT) or SIGTERM to a running ``uvg-ros run``: it stops the nodes, the
recorder closes the bag, one line says so, and the exit status is 130.

The run is config/uvg.yaml for 200 steps (over a minute of lockstep round trips here),
signalled a second after biped_sim has started the run. The bound on its end after the
signal is generous (a loaded 2-core machine; the figure itself is measured, not
asserted): what is tested is that it ends, how, and what it leaves.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import run_support

from uvg_ros.ros import rosenv
from uvg_ros.ros.bag import BagReader

REPO = Path(__file__).resolve().parents[1]
#: Bound on the run's start-up (code generation is cached), s.
START_BOUND = 300.0
#: Bound on its end after the signal, s: the point is that it ends.
STOP_BOUND = 20.0


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM],
                         ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_the_run_with_130_and_a_readable_bag(tmp_path, domain_id, signum):
    bag = tmp_path / "run.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "uvg_ros.cli", "run", "--params",
         str(REPO / "config" / "uvg.yaml"), "--steps", "200", "--bag", str(bag), "--json"],
        env=rosenv.ros_environment(domain_id=domain_id), stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    try:
        run_support.wait_for_run_start(proc, bag.with_suffix(".logs"), START_BOUND)
        # a step walked before the signal (so the summary has one to report)
        run_support.wait_for_a_step(proc, bag.with_suffix(".logs"), START_BOUND)
        pids = json.loads((bag.with_suffix(".logs") / "pids.json").read_text())["nodes"]
        proc.send_signal(signum)
        code, out, err = run_support.finish(proc, STOP_BOUND)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 130, err[-2000:]
    summary = json.loads(out)
    assert summary["status"] == "interrupted" and summary["problems"] == [], summary
    assert 0 < summary["steps"] < 200
    # the wall time's split: the loop ran from biped_sim's start of the run to the signal
    split = [summary[f"{phase}_wall_s"] for phase in ("startup", "loop", "teardown")]
    assert all(t is not None and t >= 0 for t in split) and split[1] > 0, split
    assert summary["loop_sim_per_wall"] == pytest.approx(
        summary["sim_time_s"] / summary["loop_wall_s"], rel=1e-3)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines == [f"uvg-ros run: stopped by {signum.name} after {summary['steps']} steps; "
                     f"the bag {bag} is closed"], err
    for pid in pids.values():  # every node has ended
        assert not Path(f"/proc/{pid}").exists() or \
            Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"
    reader = BagReader(bag)  # complete: read without a recovery
    assert not reader.info.truncated
    assert reader.info.counts["/gait_events"] >= summary["steps"]
