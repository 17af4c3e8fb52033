"""``uvg-ros run`` when a node dies under it (SIGKILL of the recorder, the COT monitor or
the simulator) and when the run outlasts ``--timeout``: exit status 1 and the one
problem line that says what happened, on stderr and in the JSON summary.

Each case is one run of config/uvg.yaml for 20 steps (~15 s of lockstep round trips on
this machine's 2 cores), so the kill, a few seconds after the run starts, comes well
within it. The recorder's case also recovers its unfinished recording
(``uvg-ros bag recover``).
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
import run_support

from uvg_ros.ros import rosenv
from uvg_ros.ros.bag import BagReader

REPO = Path(__file__).resolve().parents[1]
UVG = REPO / "config" / "uvg.yaml"
#: Bound on one run, its start-up included (code generation is cached), s.
BOUND = 300.0


def start_run(tmp_path: Path, domain: int, *extra: str) -> tuple[subprocess.Popen, Path]:
    bag = tmp_path / "run.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "uvg_ros.cli", "run", "--params", str(UVG),
                             "--steps", "20", "--bag", str(bag), "--json", *extra],
                            env=rosenv.ros_environment(domain_id=domain),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL)
    return proc, bag


def finish(proc: subprocess.Popen) -> tuple[int, dict, list[str]]:
    code, out, err = run_support.finish(proc, BOUND)
    assert "Traceback" not in err, err
    return code, json.loads(out), [ln for ln in err.splitlines() if ln.strip()]


def wait_until_running(proc: subprocess.Popen, bag: Path) -> dict:
    """The node pids once biped_sim has started the run and the bag has grown."""
    logs = bag.with_suffix(".logs")
    end = time.monotonic() + BOUND
    sim_log = logs / "biped_sim.log"
    while not ((logs / "pids.json").is_file() and sim_log.is_file()
               and "starting the run" in sim_log.read_text()):
        assert proc.poll() is None and time.monotonic() < end, proc.communicate()
        time.sleep(0.05)
    size = bag.stat().st_size
    while bag.stat().st_size == size:  # the recorder closes a chunk every 0.25 s
        assert proc.poll() is None and time.monotonic() < end, proc.communicate()
        time.sleep(0.05)
    time.sleep(3.0)  # a few seconds of the run in the file
    return json.loads((logs / "pids.json").read_text())["nodes"]


@pytest.mark.parametrize("node", ["recorder", "cot_monitor"])
def test_a_node_killed_under_the_run_fails_it_with_one_line(tmp_path, domain_id, node):
    proc, bag = start_run(tmp_path, domain_id)
    os.kill(wait_until_running(proc, bag)[node], signal.SIGKILL)
    code, summary, err = finish(proc)
    problem = f"{node} exited early (killed by SIGKILL)"
    assert (code, summary["status"], summary["problems"]) == (1, "error", [problem])
    assert err == [f"uvg-ros run: {problem}"]
    assert summary["exit_codes"]["biped_sim"] == 0  # stopped by the launcher, cleanly
    if node == "recorder":
        check_recovered_recording(tmp_path, bag)


def check_recovered_recording(tmp_path: Path, bag: Path):
    """The killed recorder's file lacks its footer; ``uvg-ros bag recover`` rewrites it
    with every complete chunk, and rosbags reads that. The recorder closes a chunk every
    0.25 s, so what is lost is at most that, what DDS still held, and what the simulator
    sent before the launcher stopped it: at least 80 % of the states the simulator
    published (its log's final counts) are read (issue 14's goal)."""
    assert BagReader(bag).info.truncated
    sim_log = (bag.with_suffix(".logs") / "biped_sim.log").read_text()
    counts = re.search(r"run ended: interrupted .*; states=(\d+) .*resends=(\d+)", sim_log)
    published = int(counts[1]) + int(counts[2])
    out = tmp_path / "recovered.mcap"
    done = subprocess.run([sys.executable, "-m", "uvg_ros.ros.bag", "recover", str(bag),
                           "--output", str(out)], capture_output=True, text=True,
                          timeout=120, stdin=subprocess.DEVNULL)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    recovered = BagReader(out).info
    assert not recovered.truncated
    states = recovered.counts["/joint_states"]
    assert done.stdout.startswith(f"{out}: recovered {sum(recovered.counts.values())} "
                                  f"messages ({states} on /joint_states) of {bag}")
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as reader:
        readable = sum(1 for conn, _, raw in reader.messages()
                       if conn.topic == "/joint_states"
                       and reader.deserialize(raw, conn.msgtype) is not None)
    assert readable == states >= 0.8 * published, (readable, published)


def test_a_killed_simulator_fails_the_run_with_one_line(tmp_path, domain_id):
    proc, bag = start_run(tmp_path, domain_id)
    os.kill(wait_until_running(proc, bag)["biped_sim"], signal.SIGKILL)
    code, summary, err = finish(proc)
    problem = "biped_sim ended (killed by SIGKILL) without a final status"
    assert (code, summary["status"], summary["problems"]) == (1, "error", [problem])
    assert err == [f"uvg-ros run: {problem}"]
    # The rest of the graph stopped cleanly and the recording is complete.
    assert {n: c for n, c in summary["exit_codes"].items() if n != "biped_sim"} == {
        "recorder": 0, "cot_monitor": 0, "uvg_controller": 0}
    assert not BagReader(bag).info.truncated


def test_a_run_longer_than_its_timeout_fails_with_one_line(tmp_path, domain_id):
    # 20 steps take ~15 s of round trips after a start-up of several seconds: 8 s end it.
    proc, bag = start_run(tmp_path, domain_id, "--timeout", "8")
    code, summary, err = finish(proc)
    problem = "the run took longer than --timeout 8 s"
    assert (code, summary["status"], summary["problems"]) == (1, "error", [problem])
    assert summary["detail"] == problem and summary["steps"] < 20
    assert err == [f"uvg-ros run: {problem}"]
