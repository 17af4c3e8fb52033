"""A hung DDS teardown (Fast DDS's deadlock, uvg_ros.ros.teardown) does not hang the
process: a node ends with its own exit code, and says so, a few seconds after its work
is done; one whose teardown holds the GIL (as rclpy's destroy calls do inside the
deadlock) is ended by faulthandler with exit code 1; `uvg-ros run` skips its listener's
teardown."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
import time

from uvg_ros.ros import rosenv
from uvg_ros.ros.teardown import GIL_GRACE_S, TEARDOWN_S, teardown_within


def test_a_teardown_that_ends_is_waited_for_and_one_that_hangs_is_not():
    ran = []
    assert teardown_within(lambda: ran.append(1), 5.0) is True and ran == [1]
    never = threading.Event()
    began = time.monotonic()
    assert teardown_within(never.wait, 0.3) is False
    assert 0.3 <= time.monotonic() - began < 2.0
    never.set()


# A node that is finished at once, with exit code 3, in a process whose rclpy shutdown
# blocks for good (as the Fast DDS deadlock does).
HANGS_AT_SHUTDOWN = textwrap.dedent("""
    import threading, rclpy
    from rclpy.node import Node
    from uvg_ros.ros.nodes import process

    class Done(Node):
        NAME = "done_node"
        def __init__(self):
            super().__init__(self.NAME)
            self.finished, self.exit_code = True, 3
        def close(self, reason, spin):
            print("closed:", reason, flush=True)

    rclpy.try_shutdown = lambda *a, **k: threading.Event().wait()
    raise SystemExit(process.run(Done, Done.NAME, ["done_node"]))
""")


def run_script(script: str, domain_id: int, *args: str, timeout: float = 30):
    """(the finished process, its wall time in s) of ``python -c script args`` in the
    test's domain; a process that outlives ``timeout`` fails the test."""
    began = time.monotonic()
    done = subprocess.run([sys.executable, "-c", script, *args],
                          env=rosenv.ros_environment(domain_id=domain_id),
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)
    return done, time.monotonic() - began


def test_a_node_whose_dds_teardown_hangs_exits_with_its_code(domain_id):
    done, took = run_script(HANGS_AT_SHUTDOWN, domain_id)
    assert done.returncode == 3, done.stderr[-2000:]
    assert "closed: finished" in done.stdout
    assert done.stderr.strip().splitlines()[-1] == (
        f"done_node: DDS teardown did not end within {TEARDOWN_S:g} s (Fast DDS deadlock, "
        "eProsima/Fast-DDS#6502); exiting without it")
    assert took >= TEARDOWN_S, took  # it did wait for the teardown first


# A node as above whose shutdown blocks in C with the GIL held: ctypes.PyDLL calls keep
# the GIL, as rclpy's pybind11 destroy calls do when Fast DDS deadlocks under them.
HOLDS_THE_GIL = HANGS_AT_SHUTDOWN.replace(
    "rclpy.try_shutdown = lambda *a, **k: threading.Event().wait()",
    "import ctypes\n"
    "rclpy.try_shutdown = lambda *a, **k: ctypes.PyDLL(None).sleep(600)")


def test_a_teardown_that_holds_the_gil_is_ended_by_faulthandler(domain_id):
    """No Python thread runs again, the waiting one included: faulthandler's C thread
    ends the process (exit 1, tracebacks on stderr) GIL_GRACE_S after the time limit."""
    assert HOLDS_THE_GIL != HANGS_AT_SHUTDOWN
    done, took = run_script(HOLDS_THE_GIL, domain_id)
    assert done.returncode == 1, done.stderr[-2000:]
    assert "closed: finished" in done.stdout
    assert f"Timeout (0:00:0{TEARDOWN_S + GIL_GRACE_S:g})!" in done.stderr, done.stderr[-2000:]
    assert "sleep" not in done.stdout and "DDS teardown did not end" not in done.stderr
    assert took >= TEARDOWN_S + GIL_GRACE_S, took


# `uvg-ros run --steps 1` whose listener's teardown would block for good holding the GIL
# (where a launcher can hang for good, inside Thread.start).
LISTENER_HANGS = textwrap.dedent("""
    import ctypes, sys
    from uvg_ros.ros.nodes import run_listener
    from uvg_ros.cli.main import main

    hang = lambda self: ctypes.PyDLL(None).sleep(600)
    run_listener.RunListener.close = run_listener.RunListener.destroy_node = hang
    raise SystemExit(main(["run", "--steps", "1", "--bag", sys.argv[1], "--json"]))
""")


def test_a_run_ends_without_its_listeners_teardown(tmp_path, domain_id):
    import json

    bag = tmp_path / "hung.mcap"
    done, _ = run_script(LISTENER_HANGS, domain_id, str(bag), timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["status"] == "done" and summary["steps"] == 1
    assert summary["problems"] == [] and bag.is_file()
    assert "DDS teardown" not in done.stderr and "Timeout" not in done.stderr
