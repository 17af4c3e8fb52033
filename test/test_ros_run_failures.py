"""``uvg-ros run`` when a node dies under it (SIGKILL of the recorder, the COT monitor or
the simulator; the controller before the run starts) and when the run outlasts
``--timeout``: exit status 1 and the one
problem line that says what happened, on stderr and in the JSON summary.

Each case is one run of config/uvg.yaml for 20 steps (~13 s simulated, ~10 s of lockstep
round trips on this machine's 2 cores; the killed recorder's directory case 40), so the
kill, a few seconds after the run starts, comes well within it. The recorder's case
also recovers its unfinished recording (``uvg-ros bag recover``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import run_support
import yaml

from uvg_ros.ros import rosenv
from uvg_ros.ros.bag import BagReader

REPO = Path(__file__).resolve().parents[1]
UVG = REPO / "config" / "uvg.yaml"
#: Bound on one run, its start-up included (code generation is cached), s.
BOUND = 300.0


def split_params(tmp_path: Path, split_duration: float) -> Path:
    """config/uvg.yaml with the recorder's split_duration set (biped_file absolute)."""
    data = yaml.safe_load(UVG.read_text())
    data["/**"]["ros__parameters"]["biped_file"] = str(UVG.parent / "biped.yaml")
    data["recorder"]["ros__parameters"]["split_duration"] = split_duration
    path = tmp_path / "split.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _size(bag: Path) -> int:
    """Bytes of the recording so far: the file, or a bag directory's .mcap files."""
    files = sorted(bag.glob("*.mcap")) if bag.is_dir() else [bag] if bag.exists() else []
    return sum(f.stat().st_size for f in files)


def start_run(tmp_path: Path, domain: int, *extra: str, bag_name: str = "run.mcap",
              params: Path = UVG, steps: int = 100) -> tuple[subprocess.Popen, Path]:
    """``uvg-ros run`` of ``steps`` steps in the background. 100: the tests kill a node
    a few seconds into the run, which must still be going then; 20 steps can take ~3.5 s
    on a quiet machine, and the run would end before the kill."""
    bag = tmp_path / bag_name
    proc = subprocess.Popen([sys.executable, "-m", "uvg_ros.cli", "run", "--params", str(params),
                             "--steps", str(steps), "--bag", str(bag), "--json", *extra],
                            env=rosenv.ros_environment(domain_id=domain),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL)
    return proc, bag


def finish(proc: subprocess.Popen) -> tuple[int, dict, list[str]]:
    code, out, err = run_support.finish(proc, BOUND)
    assert "Traceback" not in err, err
    return code, json.loads(out), [ln for ln in err.splitlines() if ln.strip()]


def wait_until_running(proc: subprocess.Popen, bag: Path, run_s: float = 3.0) -> dict:
    """The node pids once biped_sim has started the run, the bag has grown, and then
    ``run_s`` more seconds of the run are in it."""
    logs = bag.with_suffix(".logs")
    end = time.monotonic() + BOUND
    run_support.wait_for_run_start(proc, logs, BOUND)
    size = _size(bag)
    while _size(bag) == size:  # the recorder closes a chunk every 0.25 s
        assert proc.poll() is None and time.monotonic() < end, proc.communicate()
        time.sleep(0.05)
    time.sleep(run_s)  # a few seconds of the run in the file
    return json.loads((logs / "pids.json").read_text())["nodes"]


@pytest.mark.solo  # a loaded neighbour decides the outcome: ./test.sh runs it alone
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
        check_recovered_recording(tmp_path, bag, summary)


@pytest.mark.solo  # a loaded neighbour decides the outcome: ./test.sh runs it alone
def test_a_killed_recorders_bag_directory_opens_in_rosbags_and_recovers(tmp_path, domain_id):
    """A bag directory split every 0.25 s: after the SIGKILL, rosbags' rosbag2 reader
    opens it as it is (every finished split: metadata.yaml lists only those), and after
    ``uvg-ros bag recover DIR`` (in place) also the open split's flushed chunks; both
    hold >= 80 % of the joint states and biped states the simulator published. What is
    lost is about fixed (the last flush interval, what DDS still held for the recorder,
    what biped_sim sent until the launcher stopped it): 0.8 s of 5 s at load 5 once,
    which a kill after 3 s of the run brought to 78 %, and beside another graph test a
    kill after 6 s kept 42 %. The kill comes after 12 s of the run, of 400 steps the run
    cannot finish by then (a fast machine walks ~40, ~26 s simulated, in those 12 s); the
    kill ends the run, so the steps left cost nothing."""
    proc, bag = start_run(tmp_path, domain_id, bag_name="run",
                          params=split_params(tmp_path, 0.25), steps=400)
    os.kill(wait_until_running(proc, bag, run_s=12.0)["recorder"], signal.SIGKILL)
    code, summary, _ = finish(proc)
    assert (code, summary["problems"]) == (1, ["recorder exited early (killed by SIGKILL)"])
    published = published_counts(summary)
    before = rosbags_counts(bag, published)
    assert BagReader(bag).info.truncated
    done = subprocess.run([sys.executable, "-m", "uvg_ros.cli", "bag", "recover", str(bag)],
                          capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert done.stdout.startswith(f"{bag}: recovered ") and "run_" in done.stdout
    after = rosbags_counts(bag, published)
    assert not BagReader(bag).info.truncated
    for topic, sent in published.items():
        assert after[topic] >= before[topic] >= 0.8 * sent, (topic, before, after, published)


def published_counts(summary: dict) -> dict:
    """What biped_sim published, from its final status in the run's summary:
    /biped_state_batch (every state once, in batches) and /joint_states (its views)."""
    published = {"/biped_state_batch": summary["state_batches_published"],
                 "/joint_states": summary["joint_states_published"]}
    assert None not in published.values(), summary
    return published


def rosbags_counts(path: Path, topics) -> dict:
    """Messages per topic of ``topics`` that rosbags reads and decodes from ``path``."""
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        return {topic: sum(1 for conn, _, raw in reader.messages()
                           if conn.topic == topic
                           and reader.deserialize(raw, conn.msgtype) is not None)
                for topic in topics}


def check_recovered_recording(tmp_path: Path, bag: Path, summary: dict):
    """The killed recorder's file lacks its footer; ``uvg-ros bag recover`` rewrites it
    with every complete chunk, and rosbags reads that. The recorder closes a chunk every
    0.25 s, so what is lost is at most that, what DDS still held, and what the simulator
    sent before the launcher stopped it: at least 80 % of the states the simulator
    published (its final status's counts, in the run's summary) are read, on
    /joint_states and on /biped_state_batch alike."""
    assert BagReader(bag).info.truncated
    published = published_counts(summary)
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
    readable = rosbags_counts(out, published)
    assert readable["/joint_states"] == states
    for topic, sent in published.items():
        assert readable[topic] >= 0.8 * sent, (topic, readable, published)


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


def test_a_controller_lost_before_the_run_starts_fails_it_with_one_line(tmp_path, domain_id):
    """Killed while the nodes start (as soon as pids.json is written, long before
    biped_sim can start the run, which waits for the controller's subscription): the run
    ends on the controller's exit, not on biped_sim's 60 s start-up timeout
    ("controller_timeout (subscribers not there within 60 s)", 67 s of wall time)."""
    proc, bag = start_run(tmp_path, domain_id)
    pids = bag.with_suffix(".logs") / "pids.json"
    end = time.monotonic() + BOUND
    while not pids.is_file():
        assert proc.poll() is None and time.monotonic() < end, proc.communicate()
        time.sleep(0.01)
    os.kill(json.loads(pids.read_text())["nodes"]["uvg_controller"], signal.SIGKILL)
    code, summary, err = finish(proc)
    problem = "uvg_controller exited early (killed by SIGKILL)"
    assert (code, summary["status"], summary["problems"]) == (1, "error", [problem])
    assert err == [f"uvg-ros run: {problem}"]
    # biped_sim may still be importing when the launcher stops it (a KeyboardInterrupt,
    # not a problem of the run's); the recorder closes an empty, complete recording
    assert summary["exit_codes"]["recorder"] == 0
    assert not BagReader(bag).info.truncated


def test_a_run_longer_than_its_timeout_fails_with_one_line(tmp_path, domain_id):
    # 200 steps take over 30 s (a whole 20-step run takes ~5 s here): 8 s end it.
    proc, bag = start_run(tmp_path, domain_id, "--timeout", "8", steps=200)
    code, summary, err = finish(proc)
    problem = "the run took longer than --timeout 8 s"
    assert (code, summary["status"], summary["problems"]) == (1, "error", [problem])
    assert summary["detail"] == problem and summary["steps"] < 200
    assert err == [f"uvg-ros run: {problem}"]
