"""Running the ROS 2 stack the way a user does: ``uvg-ros run --json`` in a subprocess."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from graph_support import check_recorded_counts

from uvg_ros.ros import rosenv


def run_stack(params_file, steps: int, bag, domain_id: int, timeout: float = 900) -> dict:
    """``uvg-ros run`` of ``params_file`` for ``steps`` steps recording ``bag``, with
    ROS_DOMAIN_ID=``domain_id`` exported (the run takes a domain of its own all the
    same); asserts it succeeded without problems, that the bag holds every message the
    simulator counted (``graph_support.check_recorded_counts``), and returns its JSON
    summary."""
    env = rosenv.ros_environment()
    env["ROS_DOMAIN_ID"] = str(domain_id)
    cmd = [str(Path(sys.executable).with_name("uvg-ros")), "run", "--params",
           str(params_file), "--steps", str(steps), "--bag", str(bag), "--json"]
    if not os.path.exists(cmd[0]):
        cmd[:1] = [sys.executable, "-m", "uvg_ros.cli"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["problems"] == [] and summary["domain_id"] != domain_id, summary
    info, final = check_recorded_counts(bag)
    assert final.status == "done" and final.steps_completed == summary["steps"]
    assert info.counts["/cot_report"] == summary["steps"]
    return summary


def finish(proc: subprocess.Popen, timeout: float) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``proc`` once it ends; killed (and still read) if
    it outlives ``timeout`` s, so a hung run fails its test instead of hanging it."""
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, out, err


def wait_for_run_start(proc: subprocess.Popen, logs: Path, bound: float) -> None:
    """Until ``uvg-ros run`` (``proc``, logging to ``logs``) has written its pids and
    biped_sim has logged the start of the run; fails if the run ends or ``bound`` s pass
    first."""
    end = time.monotonic() + bound
    sim_log = logs / "biped_sim.log"
    while not ((logs / "pids.json").is_file() and sim_log.is_file()
               and "starting the run" in sim_log.read_text()):
        assert proc.poll() is None and time.monotonic() < end, proc.communicate()
        time.sleep(0.05)


def wait_for_a_step(proc: subprocess.Popen, logs: Path, bound: float) -> None:
    """Until the run's COT monitor has logged a completed step (an event of the run, not
    a time: a loaded machine walks slower); fails if the run ends or ``bound`` s pass."""
    end = time.monotonic() + bound
    monitor_log = logs / "cot_monitor.log"
    while not (monitor_log.is_file() and re.search(r"step \d+: COT", monitor_log.read_text())):
        assert proc.poll() is None and time.monotonic() < end, proc.communicate()
        time.sleep(0.05)
