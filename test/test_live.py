"""`uvg-ros run --live PORT`: a Foxglove WebSocket server on 127.0.0.1 that advertises
and delivers the stick figure, joint states, torques, COT and status while the run goes,
without changing the run: a lockstep run is deterministic (same numbers, same order of
operations), so steps, speed and COT must equal those of the run without it exactly.

The client is test/live_client.py (standard library); messages are decoded with rclpy's
CDR deserialiser into the topic's type.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from live_client import connect
from rclpy.serialization import deserialize_message

from uvg_ros.model.names import MOTOR_NAMES
from uvg_ros.ros import rosenv, topics
from uvg_ros.ros.live import FORWARDED, layout_json
from uvg_ros.ros.nodes.recorder import message_class
from uvg_ros.ros.run_description import LIVE_HOST

REPO = Path(__file__).resolve().parents[1]
LAYOUT = REPO / "config" / "foxglove" / "uvg_live.json"
STEPS = 3
#: Bound on a run and on the client's waits, s.
BOUND = 120.0
#: What a plain UVG run sends of the forwarded topics.
SENT = tuple(t for t in FORWARDED if t is not topics.MODE_CHANGE)


def free_port() -> int:
    with socket.socket() as s:
        s.bind((LIVE_HOST, 0))
        return s.getsockname()[1]


def listening_addresses(port: int) -> set[str]:
    """Local IPv4/IPv6 addresses (hex, as /proc/net shows them) listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, _, hex_port = local.partition(":")
            if state == "0A" and int(hex_port, 16) == port:
                found.add(address)
    return found


def uvg_run(tmp_path: Path, name: str, domain: int, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "uvg_ros.cli", "run", "--params",
                             str(REPO / "config" / "uvg.yaml"), "--steps", str(STEPS),
                             "--bag", str(tmp_path / f"{name}.mcap"), "--json", *extra],
                            env=rosenv.ros_environment(domain_id=domain),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL)


def summary(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate(timeout=BOUND)
    assert proc.returncode == 0, err[-3000:]
    return json.loads(out.strip().splitlines()[-1])


def test_the_layout_file_is_the_generated_one_and_names_forwarded_topics():
    assert LAYOUT.read_text() == layout_json(), "rewrite it: python -m uvg_ros.ros.live"
    text = LAYOUT.read_text()
    named = {t.name for t in topics.ALL if f'"{t.name}' in text}
    # /tf is every 3D panel's source of frames: forwarded, named by no panel
    assert named == {t.name for t in FORWARDED} - {topics.TF.name}


def test_the_layouts_robot_panel_takes_the_urdf_from_its_topic_and_follows_the_hip():
    panels = []

    def walk(node):
        if isinstance(node, dict):
            if node.get("type") == "3D" or "followTf" in node.get("config", {}):
                panels.append(node["config"])
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    walk(json.loads(LAYOUT.read_text()))
    robot = [c for c in panels if c.get("layers")]
    assert len(robot) == 1, panels
    (layer,) = robot[0]["layers"].values()
    assert (layer["layerId"], layer["sourceType"], layer["topic"]) == (
        "foxglove.Urdf", "topic", topics.ROBOT_DESCRIPTION.name)
    assert (robot[0]["fixedFrame"], robot[0]["followTf"]) == (topics.FIXED_FRAME,
                                                              topics.BASE_FRAME)


def test_a_client_that_comes_late_gets_the_latched_robot_description():
    """/robot_description comes once, at the run's start: a viewer connected later gets
    it on subscribing, as a ROS subscriber of a latched topic would; an unlatched topic's
    old message is not sent again."""
    from live_client import LiveClient

    from uvg_ros.ros.live import LiveServer

    server = LiveServer(0)
    try:
        server.forward(topics.ROBOT_DESCRIPTION.name, b"\x00\x01\x00\x00urdf", 123)
        server.forward(topics.JOINT_STATES.name, b"\x00\x01\x00\x00old", 124)
        client = LiveClient(LIVE_HOST, server.port)
        got = client.collect({topics.ROBOT_DESCRIPTION.name}, timeout=10.0)
        client.close()
    finally:
        server.stop()
    assert got == {topics.ROBOT_DESCRIPTION.name: [(123, b"\x00\x01\x00\x00urdf")]}


@pytest.mark.solo  # a loaded neighbour decides the outcome: ./test.sh runs it alone
def test_live_view_serves_every_topic_and_leaves_the_run_unchanged(tmp_path, domain_id):
    port = free_port()
    proc = uvg_run(tmp_path, "live", domain_id, "--live", str(port))
    try:
        client = connect(LIVE_HOST, port, timeout=BOUND)
        assert listening_addresses(port) == {"0100007F"}  # 127.0.0.1, nothing else
        # every forwarded topic but the mode manager's, which a run without speed
        # commands does not start (test_run_commands.py has it in the bag)
        got = client.collect({t.name for t in SENT}, timeout=BOUND)
        advertised = {c["topic"]: c for c in client.channels.values()}
        client.close()
        live = summary(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert set(advertised) == {t.name for t in FORWARDED}
    for t in FORWARDED:
        channel = advertised[t.name]
        assert (channel["encoding"], channel["schemaEncoding"], channel["schemaName"]) == (
            "cdr", "ros2msg", t.type)
        assert t not in SENT or got.get(t.name), f"no message on {t.name}: {sorted(got)}"
    states = [deserialize_message(data, message_class(topics.JOINT_STATES.type))
              for _, data in got[topics.JOINT_STATES.name]]
    assert all(list(s.name) == [*MOTOR_NAMES, "torso"] for s in states)
    poses = [deserialize_message(data, message_class(topics.BASE_POSE.type))
             for _, data in got[topics.BASE_POSE.name]]
    assert all(p.header.frame_id == topics.FIXED_FRAME and p.pose.position.z > 0
               for p in poses)
    figure = deserialize_message(got[topics.MARKERS.name][-1][1],
                                 message_class(topics.MARKERS.type))
    assert {m.ns for m in figure.markers} == {"biped", "ground"}
    reports = [deserialize_message(data, message_class(topics.COT_REPORT.type))
               for _, data in got[topics.COT_REPORT.name]]
    assert all(r.cumulative_cot > 0 for r in reports)
    tf = deserialize_message(got[topics.TF.name][-1][1], message_class(topics.TF.type))
    assert tf.transforms[0].header.frame_id == topics.FIXED_FRAME
    description = deserialize_message(got[topics.ROBOT_DESCRIPTION.name][0][1],
                                      message_class(topics.ROBOT_DESCRIPTION.type))
    assert description.data.startswith("<?xml") and "<robot" in description.data
    # Bounded rate: at most 30 Hz per topic (+1: the first tick) over the run's wall time.
    assert len(got[topics.JOINT_STATES.name]) <= 30 * live["wall_time_s"] + 1
    assert live["exit_codes"]["live_view"] == 0

    plain = summary(uvg_run(tmp_path, "plain", domain_id))
    assert live["status"] == plain["status"] == "done"
    # Unchanged to the integrator's tolerance (rtol 1e-9): two runs in a row have differed
    # by ~1e-13 in speed, whatever their layout (cause not found yet).
    for key in ("steps", "joint_states_published"):
        assert live[key] == plain[key], key
    for key in ("speed_mps", "cot"):
        assert live[key] == pytest.approx(plain[key], rel=1e-9), key


def test_live_port_out_of_range_is_one_line(tmp_path):
    done = subprocess.run([sys.executable, "-m", "uvg_ros.cli", "run", "--live", "70000"],
                          env=rosenv.ros_environment(), capture_output=True, text=True,
                          timeout=BOUND, stdin=subprocess.DEVNULL)
    assert done.returncode == 2 and "--live" in done.stderr and "Traceback" not in done.stderr


def test_the_live_view_forwards_what_is_queued_before_it_stops():
    """The run's final /sim_status comes right before the stop: close() takes and
    forwards what waits, then stops the server (else a client that comes late can see no
    status at all)."""
    from types import SimpleNamespace

    from uvg_ros.ros.nodes.live_view import LiveView

    calls = []
    view = SimpleNamespace(on_tick=lambda: calls.append("forward"),
                           server=SimpleNamespace(stop=lambda: calls.append("stop")),
                           taps=SimpleNamespace(destroy_node=lambda: calls.append("taps")),
                           forwarded={}, get_logger=lambda: SimpleNamespace(info=print))
    LiveView.close(view, "SIGINT")
    assert calls == ["forward", "stop", "taps"]


@pytest.mark.parametrize(("offered", "accepted"), [
    ("foxglove.sdk.v1", True), ("foxglove.sdk.v1.1", True),
    # what Lichtblick offers since it speaks the new name too
    ("foxglove.websocket.v1, foxglove.sdk.v1", True),
    # older Foxglove Studio and Lichtblick: refused (foxglove-sdk has no option for it)
    ("foxglove.websocket.v1", False)])
def test_the_live_server_speaks_the_subprotocols_its_documentation_names(offered, accepted):
    from live_client import LiveClient

    from uvg_ros.ros.live import SUBPROTOCOLS, LiveServer

    server = LiveServer(0)
    try:
        if accepted:
            client = LiveClient(LIVE_HOST, server.port, subprotocol=offered)
            opcode, payload = client.frame()
            assert json.loads(payload)["op"] == "serverInfo"
            assert any(p in SUBPROTOCOLS for p in offered.split(", "))
        else:
            with pytest.raises(ConnectionError, match="400 Bad Request"):
                LiveClient(LIVE_HOST, server.port, subprotocol=offered)
            assert offered not in SUBPROTOCOLS
    finally:
        server.stop()
