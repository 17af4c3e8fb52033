"""`uvg-ros run` killed with SIGKILL leaves no node behind and a readable recording.

The launcher cannot stop anyone after a SIGKILL; its nodes die because the kernel sends
each of them SIGTERM when the launcher ends (PR_SET_PDEATHSIG), and SIGTERM is a clean
stop: the recorder takes what is queued, writes the summary and closes the MCAP file.
Processes are identified by pid and start time (``/proc/<pid>/stat``), so a reused pid
cannot pass for a survivor; a zombie (exited, not yet reaped by its new parent) counts
as gone.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from uvg_ros.ros import rosenv
from uvg_ros.ros.bag import BagReader

REPO = Path(__file__).resolve().parents[1]
#: Bound on start-up and on the nodes' end after the kill (the recorder takes <= 5 s
#: to drain its queue, then writes the summary), s. Start-up (biped_sim's gait search
#: and model build) took over 60 s on this 2-core machine under a load of 5-9.
BOUND = 300.0


def start_time(pid: int) -> int | None:
    """Start time of a live process (clock ticks since boot); None if gone or a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = stat.rpartition(")")[2].split()  # after "pid (comm)"
    return None if fields[0] in ("Z", "X") else int(fields[19])


def children(pid: int) -> set[int]:
    found = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        found.update(int(c) for c in (task / "children").read_text().split())
    return found


def wait_for(condition, what: str, proc, timeout: float = BOUND):
    end = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, f"uvg-ros run ended before {what}: {proc.communicate()}"
        assert time.monotonic() < end, f"no {what} within {timeout:g} s"
        time.sleep(0.05)


def test_sigkill_of_uvg_ros_run_leaves_no_node_and_a_readable_bag(tmp_path, domain_id):
    bag = tmp_path / "killed.mcap"
    logs = bag.with_suffix(".logs")
    env = rosenv.ros_environment(domain_id=domain_id)
    with socket.socket() as s:  # a free port for the live view, a node like the others
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # 20 steps take ~15 s of lockstep round trips: the kill comes well within the run.
    proc = subprocess.Popen([sys.executable, "-m", "uvg_ros.cli", "run", "--params",
                             str(REPO / "config" / "uvg.yaml"), "--steps", "20", "--bag",
                             str(bag), "--live", str(port), "--json"], env=env,
                            stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    try:
        sim_log = logs / "biped_sim.log"
        wait_for(lambda: (logs / "pids.json").is_file() and sim_log.is_file()
                 and "starting the run" in sim_log.read_text(), "start of the run", proc)
        record = json.loads((logs / "pids.json").read_text())
        assert record["launcher"] == proc.pid
        nodes = record["nodes"]
        assert set(nodes) == {"recorder", "cot_monitor", "uvg_controller", "live_view",
                              "biped_sim"}
        # The record is the launcher's children, as the kernel sees them.
        assert children(proc.pid) == set(nodes.values())
        started = {name: start_time(pid) for name, pid in nodes.items()}
        assert None not in started.values(), started
        # Some of the run recorded: the recorder flushes every 0.25 s, so the file grows.
        size = bag.stat().st_size
        wait_for(lambda: bag.stat().st_size > size, "recorded message", proc)
        proc.send_signal(signal.SIGKILL)
        proc.wait(BOUND)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()

    def survivors() -> dict:
        return {name: pid for name, pid in nodes.items()
                if start_time(pid) == started[name]}

    end = time.monotonic() + BOUND
    while survivors() and time.monotonic() < end:
        time.sleep(0.1)
    left = survivors()
    for pid in left.values():  # leave nothing behind for the next test
        os.kill(pid, signal.SIGKILL)
    assert not left, f"node processes survived the launcher's SIGKILL: {left}"

    # A complete file (summary and all), not a truncated one.
    reader = BagReader(bag)
    info = reader.info
    assert not info.truncated
    recorded = info.counts["/joint_states"]
    assert recorded > 0
    metadata = info.metadata["uvg_ros_recorder"]
    assert metadata["stopped_by"] == "SIGTERM"  # the death signal, handled
    assert int(metadata["received /joint_states"]) == recorded

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    with open(bag, "rb") as f:
        mcap = make_reader(f, decoder_factories=[DecoderFactory()])
        assert mcap.get_summary() is not None
        decoded = sum(1 for _ in mcap.iter_decoded_messages())
    with AnyReader([bag]) as ar:
        assert sum(1 for conn, _, raw in ar.messages()
                   if ar.deserialize(raw, conn.msgtype) is not None) == decoded
    assert decoded == sum(info.counts.values())


def _segment(directory: Path, ident: str, age_s: float) -> tuple[Path, Path]:
    """A Fast DDS segment file and its lock file, ``age_s`` old."""
    segment, lock = directory / f"fastdds_{ident}", directory / f"fastdds_{ident}_el"
    for path in (segment, lock):
        path.write_bytes(b"")
        os.utime(path, (time.time() - age_s,) * 2)
    return segment, lock


def test_dead_shm_segments_go_and_live_or_new_ones_stay(tmp_path):
    """Fast DDS's segments of participants that ended without teardown are removed; a
    segment whose lock is held (its participant lives), one just created, and files of
    other names stay."""
    import fcntl

    dead = _segment(tmp_path, "0123456789abcdef", 60.0)
    held = _segment(tmp_path, "fedcba9876543210", 60.0)
    new = _segment(tmp_path, "00000000ffffffff", 0.0)
    port = tmp_path / "fastdds_port7411_el"
    port.write_bytes(b"")
    os.utime(port, (time.time() - 60.0,) * 2)
    with open(held[1], "rb") as holder:
        fcntl.flock(holder, fcntl.LOCK_EX)  # as a living participant holds its lock
        assert rosenv.remove_dead_shm_segments(tmp_path) == 1
    assert not any(p.exists() for p in dead)
    assert all(p.exists() for p in (*held, *new, port))
    # the lock released (its participant gone): removed next time; the new one once old
    assert rosenv.remove_dead_shm_segments(tmp_path) == 1
    assert rosenv.remove_dead_shm_segments(tmp_path, min_age_s=0.0) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [port.name]
