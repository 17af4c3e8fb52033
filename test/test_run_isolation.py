"""`uvg-ros run` is isolated whatever the environment, and its exit status is the truth.

Each run takes a DDS domain of its own (an exported ROS_DOMAIN_ID is not used), held by
a machine-wide lock file; a domain with a DDS participant's ports bound is skipped, and
``--domain N`` is refused when another process holds N's lock or a discovery probe finds
a node on it. During a run only the run's own nodes may
publish on its topics; a foreign publisher, a command biped_sim rejected from one, a
lost message or a node that exits non-zero fails the run with a line saying why.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import rclpy
import run_support
import yaml
from graph_support import check_recorded_counts
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from uvg_ros_msgs.msg import EffortCommand

from uvg_ros.ros import rosenv
from uvg_ros.ros.node_settings import RecorderSettings
from uvg_ros.ros.nodes.common import qos
from uvg_ros.ros.topics import EFFORT_COMMAND

REPO = Path(__file__).resolve().parents[1]
UVG = REPO / "config" / "uvg.yaml"
#: Bound on one run (3 steps take ~10 s of lockstep round trips; two runs share 2 cores).
BOUND = 300.0


def uvg_ros_run(*args: str, exported_domain: int) -> subprocess.Popen:
    """``uvg-ros run`` with ROS_DOMAIN_ID=``exported_domain`` exported, as in a ROS shell."""
    env = rosenv.ros_environment()
    env["ROS_DOMAIN_ID"] = str(exported_domain)
    return subprocess.Popen([sys.executable, "-m", "uvg_ros.cli", "run", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL)


def finish(proc: subprocess.Popen, timeout: float = BOUND) -> tuple[int, str, str]:
    return run_support.finish(proc, timeout)


def stderr_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err and len(lines) == 1, err
    return lines[0]


class Squatter:
    """A ROS node of this test process in domain ``domain`` (own context), optionally
    publishing a wrong EffortCommand on /effort_command every ``spin`` call."""

    def __init__(self, domain: int, name: str, publish: bool = False):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.pub = self.node.create_publisher(EffortCommand, EFFORT_COMMAND.name,
                                              qos(EFFORT_COMMAND)) if publish else None

    def spin(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if self.pub is not None:
                msg = EffortCommand(name=["intruder"], effort=[1.0])
                msg.header.stamp.sec = 10**6  # answers no state (stamp 0 would be a duplicate)
                self.pub.publish(msg)
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def test_two_runs_on_one_exported_domain_each_get_their_own(tmp_path, domain_id):
    runs = [uvg_ros_run("--params", str(UVG), "--steps", "3", "--bag",
                        str(tmp_path / f"run{i}.mcap"), "--json", exported_domain=domain_id)
            for i in range(2)]
    summaries = []
    for proc in runs:
        code, out, err = finish(proc)
        assert code == 0, err[-2000:]
        summaries.append(json.loads(out))
    for i, s in enumerate(summaries):
        assert s["status"] == "done" and s["steps"] == 3 and s["problems"] == []
        assert s["rejected_commands"] == 0 and s["joint_states_lost"] == 0
        assert s["joint_states_published"] == s["recorded"]["/joint_states"] > 0
        # Nothing of the other run in this one's bag, nothing of its own missing.
        check_recorded_counts(tmp_path / f"run{i}.mcap")
    domains = {s["domain_id"] for s in summaries}
    assert len(domains) == 2 and domain_id not in domains


def test_domain_held_by_another_process_is_refused(tmp_path, domain_id):
    # The domain_id fixture holds the domain's lock file, as every run and test does.
    code, _, err = finish(uvg_ros_run("--params", str(UVG), "--steps", "1", "--bag",
                                      str(tmp_path / "x.mcap"), "--domain", str(domain_id),
                                      exported_domain=domain_id), 60)
    assert code == 2
    assert stderr_line(err) == (
        f"uvg-ros: error: --domain {domain_id}: in use by another uvg-ros run or test on "
        f"this machine (lock {rosenv.domain_lock_file(domain_id)})")
    assert not (tmp_path / "x.logs").exists()  # nothing started


def test_the_socket_tables_show_a_domains_participants_at_once():
    """rosenv.domain_ports_in_use reads the kernel's UDP tables: a node's two unicast
    ports in its domain's RTPS range while it lives, none after; a socket bound in
    another domain's range does not count."""
    domain = rosenv.free_domain_id()
    try:
        base = rosenv.RTPS_PORT_BASE + rosenv.RTPS_DOMAIN_GAIN * domain
        assert rosenv.domain_ports_in_use(domain) == []
        squatter = Squatter(domain, "squatter")
        try:
            ports = rosenv.domain_ports_in_use(domain)
            assert ports and len(ports) >= 2 and all(base <= p < base + 250 for p in ports)
        finally:
            squatter.close()
        assert rosenv.domain_ports_in_use(domain) == []
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", base + 250 + 60))  # the next domain's range
            assert rosenv.domain_ports_in_use(domain) == []
            assert base + 250 + 60 in rosenv.domain_ports_in_use(domain + 1)
    finally:
        rosenv.release_domain_id(domain)


def test_a_free_domain_with_a_participant_in_it_is_skipped(monkeypatch):
    """claim_domain skips an unlocked domain whose RTPS ports are bound (a DDS
    participant that holds no lock file) and takes the next one, without a probe."""
    from uvg_ros.ros.launch import launcher

    first, second = rosenv.free_domain_id(), rosenv.free_domain_id()
    rosenv.release_domain_id(first)
    rosenv.release_domain_id(second)
    offered = iter([first, second])

    def free(exclude=()):
        domain = next(offered)
        assert domain not in exclude and rosenv.claim_domain_id(domain)
        return domain

    monkeypatch.setattr(rosenv, "free_domain_id", free)
    base = rosenv.RTPS_PORT_BASE + rosenv.RTPS_DOMAIN_GAIN * first
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", base + 10 + 2 * 60))  # a participant's unicast port
        try:
            assert launcher.claim_domain(None) == second
            assert rosenv.claim_domain_id(first)  # given back when skipped
        finally:
            rosenv.release_domain_id(first)
            rosenv.release_domain_id(second)


def test_domain_with_a_node_on_it_is_refused(tmp_path):
    domain = rosenv.free_domain_id()
    rosenv.release_domain_id(domain)  # no lock: only the probe can see the node
    squatter = Squatter(domain, "squatter")
    try:
        proc = uvg_ros_run("--params", str(UVG), "--steps", "1", "--bag",
                           str(tmp_path / "x.mcap"), "--domain", str(domain),
                           exported_domain=domain)
        while proc.poll() is None:
            squatter.spin(0.1)  # answer discovery while the probe looks
        code, _, err = finish(proc, 60)
    finally:
        squatter.close()
    assert code == 2, (_, err)
    assert stderr_line(err) == (f"uvg-ros: error: --domain {domain}: in use, ROS nodes "
                                "found on it: /squatter")


def test_a_foreign_publisher_on_effort_command_fails_the_run(tmp_path, domain_id):
    bag = tmp_path / "foreign.mcap"
    logs = bag.with_suffix(".logs")
    proc = uvg_ros_run("--params", str(UVG), "--steps", "20", "--bag", str(bag), "--json",
                       exported_domain=domain_id)
    end = time.monotonic() + BOUND
    sim_log = logs / "biped_sim.log"
    while not ((logs / "pids.json").is_file() and sim_log.is_file()
               and "starting the run" in sim_log.read_text()):
        assert proc.poll() is None and time.monotonic() < end, finish(proc, 10)
        time.sleep(0.05)
    domain = json.loads((logs / "pids.json").read_text())["domain_id"]
    assert domain != domain_id

    # A second run asking for the domain this one uses is refused (its lock is held).
    code, _, err = finish(uvg_ros_run("--params", str(UVG), "--steps", "1", "--bag",
                                      str(tmp_path / "second.mcap"), "--domain", str(domain),
                                      exported_domain=domain_id), 60)
    assert code == 2 and f"--domain {domain}: in use" in stderr_line(err)

    intruder = Squatter(domain, "intruder", publish=True)
    try:
        while proc.poll() is None and time.monotonic() < end:
            intruder.spin(0.2)
    finally:
        intruder.close()
    code, out, err = finish(proc, 60)
    assert code == 1, err
    summary = json.loads(out)
    assert summary["status"] == "failed" and summary["steps"] == 20
    foreign = ("foreign publisher on /effort_command: /intruder (only /uvg_controller may "
               "publish it)")
    assert foreign in summary["problems"]
    assert any(p.startswith("biped_sim rejected") and "not the run's controller" in p
               for p in summary["problems"]), summary["problems"]
    assert f"uvg-ros run: {foreign}" in err.splitlines()


def test_a_recorder_start_failure_says_why_in_one_line(tmp_path, domain_id):
    # A recorded topic whose type is not installed: the recorder finds it as it starts.
    # (A bag path it could not write is refused before any node: test_run_arguments.py.)
    data = yaml.safe_load(UVG.read_text())
    data["/**"]["ros__parameters"]["biped_file"] = str(REPO / "config" / "biped.yaml")
    data["recorder"]["ros__parameters"]["topics"] = [
        *RecorderSettings().topics, "/extra:no_such_msgs/msg/Thing"]
    params = tmp_path / "extra.yaml"
    params.write_text(yaml.safe_dump(data))
    code, out, err = finish(uvg_ros_run("--params", str(params), "--steps", "1", "--bag",
                                        str(tmp_path / "run.mcap"),
                                        exported_domain=domain_id), 120)
    assert code == 1
    assert stderr_line(err) == (
        "uvg-ros run: recorder exited early (code 1): recorder: parameter 'topics': type "
        "no_such_msgs/msg/Thing is not installed")
    assert out.startswith("run: error (recorder exited early (code 1): recorder: "), out


def test_unnamed_endpoints_count_as_foreign_only_at_the_end_and_not_for_our_own():
    """The graph names an endpoint's node after the endpoint appears, and a stopping
    node's name can leave before its endpoints: an unnamed publisher is left for later;
    at the final check it is foreign unless it may be the run's own node (whose named
    endpoint is then missing)."""
    from types import SimpleNamespace

    from uvg_ros.ros.nodes.common import UNKNOWN_NODE_NAME
    from uvg_ros.ros.nodes.run_listener import foreign_lines

    def ep(name, ns="/"):
        return SimpleNamespace(node_name=name, node_namespace=ns)

    expected = {"/cot_report": "cot_monitor"}
    unnamed = "_NODE_NAMESPACE_UNKNOWN_"
    lone_unnamed = {"/cot_report": [ep(UNKNOWN_NODE_NAME, unnamed)]}
    beside_ours = {"/cot_report": [ep("cot_monitor"), ep(UNKNOWN_NODE_NAME, unnamed)]}
    foreign = (f"foreign publisher on /cot_report: {unnamed}/{UNKNOWN_NODE_NAME} "
               "(only /cot_monitor may publish it)")
    assert foreign_lines(lone_unnamed, expected, final=False) == []
    assert foreign_lines(lone_unnamed, expected, final=True) == []
    assert foreign_lines(beside_ours, expected, final=False) == []
    assert foreign_lines(beside_ours, expected, final=True) == [foreign]
    two = {"/cot_report": [ep("cot_monitor"), ep("cot_monitor"), ep("intruder")]}
    assert foreign_lines(two, expected, final=False) == [
        "foreign publisher on /cot_report: /intruder, a second /cot_monitor "
        "(only /cot_monitor may publish it)"]
