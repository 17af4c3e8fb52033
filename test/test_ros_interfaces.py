"""The interface package uvg_ros_msgs and the run-time environment of uvg_ros.ros.rosenv.

Messages must import in this interpreter, survive a CDR round trip, and travel
between two processes over Fast DDS on loopback, in a domain of the test's own.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

from rclpy.serialization import deserialize_message, serialize_message
from uvg_ros_msgs.msg import (
    BipedState,
    BipedStateBatch,
    ControllerDiagnostics,
    CotReport,
    EffortCommand,
    GaitEvent,
    ModeChange,
    SimStatus,
    WalkCommand,
)

from uvg_ros.ros import rosenv

#: Bound on any one child process, s. Discovery on loopback takes ~1 s here.
CHILD_TIMEOUT = 60.0


def run_python(code: str, env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=CHILD_TIMEOUT,
        stdin=subprocess.DEVNULL,
    )


def test_every_message_round_trips_through_cdr():
    samples = [
        GaitEvent(
            step_index=7,
            stance_leg=GaitEvent.LEG_2,
            event=GaitEvent.EVENT_HEELSTRIKE,
            hip_x=1.25,
            step_length=0.31,
            step_period=0.72,
            impact_energy_loss=0.04,
            detail="ok",
        ),
        EffortCommand(state_seq=2**40, name=["hip_1", "knee_1"], effort=[1.5, -0.25],
                      controller="uvg"),
        CotReport(step_index=3, step_cot=0.012, cumulative_cot=0.013, step_energy=0.5,
                  cumulative_energy=2.0, step_distance=0.3, cumulative_distance=1.2, speed=0.4),
        ControllerDiagnostics(controller="nmpc", solve_time=0.01, solver_status="Solve_Succeeded",
                              success=True, cost=1.5, tracking_error=0.02, fallback_count=1,
                              update_count=40),
        SimStatus(status=SimStatus.STATUS_CONTROLLER_TIMEOUT, steps_completed=4, sim_time=3.5,
                  rejected_commands=2, missed_deadlines=1, detail="no command for 0.1 s"),
        BipedState(seq=2**40, stance_leg=BipedState.LEG_2, name=["hip_x", "hip_y", "torso"],
                   position=[0.5, 0.9, 0.1], velocity=[0.3, -0.1, 2.0]),
        WalkCommand(stop=False, speed=0.3),
        ModeChange(previous_mode=ModeChange.MODE_STANDING, mode=ModeChange.MODE_INITIATION,
                   deactivate=["stand"], activate=["initiation"], target_speed=0.3,
                   a_star=-0.0105, step_index=0, refused=False, reason="commanded 0.3 m/s"),
        BipedStateBatch(first_seq=5, states=[
            BipedState(seq=5 + i, stance_leg=BipedState.LEG_1, name=["hip_x"],
                       position=[0.1 * i], velocity=[0.3], effort_name=["leg1_hip"],
                       effort=[1.5 - i]) for i in range(3)]),
    ]
    for msg in samples:
        msg.header.stamp.sec = 12
        msg.header.stamp.nanosec = 500_000_000
        msg.header.frame_id = "world"
        back = deserialize_message(serialize_message(msg), type(msg))
        assert back == msg


def test_message_constants_name_the_documented_values():
    assert (GaitEvent.LEG_1, GaitEvent.LEG_2) == (1, 2)
    assert (BipedState.LEG_1, BipedState.LEG_2) == (1, 2)
    events = {v for k, v in vars(GaitEvent).items() if k.startswith("EVENT_")}
    assert events == {"heelstrike", "fall", "scuff", "knee_buckle", "no_liftoff",
                      "nonfinite", "timeout", "done"}
    statuses = {v for k, v in vars(SimStatus).items() if k.startswith("STATUS_")}
    assert {"running", "done", "fall", "controller_timeout"} <= statuses


def test_ros_environment_adds_defaults_and_keeps_what_is_set(domain_id):
    env = rosenv.ros_environment({"PATH": "/bin", "LD_LIBRARY_PATH": "/mine"},
                                 domain_id=domain_id)
    prefix = str(rosenv.ros_prefix())
    assert env["AMENT_PREFIX_PATH"] == prefix
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == str(domain_id)
    libs = env["LD_LIBRARY_PATH"].split(os.pathsep)
    assert libs[0] == os.path.join(prefix, "lib") and libs[-1] == "/mine"
    # Applying it twice changes nothing; values the caller set win.
    assert rosenv.ros_environment(env) == env
    mine = {"AMENT_PREFIX_PATH": "/opt/ros/x", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    env = rosenv.ros_environment(mine)
    assert env["AMENT_PREFIX_PATH"] == "/opt/ros/x"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert "ROS_DOMAIN_ID" not in env


def test_ros_environment_gives_runs_a_fast_heartbeat_unless_told_otherwise():
    """Our Fast DDS profile: reliable writers' heartbeat every 0.1 s (Fast DDS's default
    3 s made every run's end wait ~3 s for acknowledgements) and participants'
    announcements every 0.5 s; a caller's own profile file, under either of Fast DDS's
    names, wins."""
    env = rosenv.ros_environment({"PATH": "/bin"})
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(rosenv.FASTDDS_PROFILE)
    ns = {"dds": "http://www.eprosima.com"}
    writer = ET.parse(rosenv.FASTDDS_PROFILE).getroot().find(
        "dds:profiles/dds:data_writer", ns)
    assert writer.get("is_default_profile") == "true"
    period = writer.find("dds:times/dds:heartbeat_period", ns)
    assert (period.findtext("dds:sec", namespaces=ns),
            period.findtext("dds:nanosec", namespaces=ns)) == ("0", "100000000")
    # ...and participants announce every 0.5 s (Fast DDS's 3 s left a reader of the
    # launcher's unmatched until then in half of all runs: the first state ~1 s late)
    participant = ET.parse(rosenv.FASTDDS_PROFILE).getroot().find(
        "dds:profiles/dds:participant", ns)
    assert participant.get("is_default_profile") == "true"
    announce = participant.find("dds:rtps/dds:builtin/dds:discovery_config/"
                                "dds:leaseAnnouncement", ns)
    assert (announce.findtext("dds:sec", namespaces=ns),
            announce.findtext("dds:nanosec", namespaces=ns)) == ("0", "500000000")
    for name in ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE"):
        env = rosenv.ros_environment({name: "/mine.xml"})
        assert env[name] == "/mine.xml"
        assert env.get("FASTDDS_DEFAULT_PROFILES_FILE", "/mine.xml") == "/mine.xml"


def test_free_domain_ids_differ_until_released():
    first, second = rosenv.free_domain_id(), rosenv.free_domain_id()
    try:
        assert first != second
        assert first in rosenv.DOMAIN_ID_RANGE and second in rosenv.DOMAIN_ID_RANGE
    finally:
        rosenv.release_domain_id(first)
        rosenv.release_domain_id(second)


def test_ros_environment_alone_lets_a_child_load_rclpy_and_our_messages(domain_id):
    """No bootstrapper re-exec, no inherited library path or ament prefix."""
    base = {k: v for k, v in os.environ.items()
            if k not in ("LD_LIBRARY_PATH", "AMENT_PREFIX_PATH")}
    base["_ROS_WHEELS_BOOTSTRAP_COMPLETE"] = "1"
    code = """
        import os
        from ament_index_python.packages import get_package_share_directory
        import rclpy
        from uvg_ros_msgs.msg import GaitEvent
        share = get_package_share_directory("uvg_ros_msgs")
        assert os.path.isfile(os.path.join(share, "msg", "GaitEvent.msg")), share
        with rclpy.init():
            node = rclpy.create_node("env_probe")
            node.create_publisher(GaitEvent, "gait_event", 1).publish(GaitEvent(event="done"))
        print("OK")
    """
    result = run_python(code, rosenv.ros_environment(base, domain_id=domain_id))
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith("OK")


LISTENER = """
    import json, sys, time
    import rclpy
    from uvg_ros_msgs.msg import GaitEvent

    want, deadline = int(sys.argv[1]), time.monotonic() + float(sys.argv[2])
    got = []
    with rclpy.init():
        node = rclpy.create_node("gait_listener")
        node.create_subscription(GaitEvent, "gait_event", got.append, 10)
        while len(got) < want and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    print(json.dumps([
        {"sec": m.header.stamp.sec, "step_index": m.step_index, "stance_leg": m.stance_leg,
         "event": m.event, "hip_x": m.hip_x, "detail": m.detail}
        for m in got
    ]))
    sys.exit(0 if len(got) >= want else 1)
"""

TALKER = """
    import sys, time
    import rclpy
    from uvg_ros_msgs.msg import GaitEvent

    deadline = time.monotonic() + float(sys.argv[1])
    with rclpy.init():
        node = rclpy.create_node("gait_talker")
        pub = node.create_publisher(GaitEvent, "gait_event", 10)
        i = 0
        while rclpy.ok() and time.monotonic() < deadline:  # SIGTERM shuts the context down
            msg = GaitEvent(step_index=i, stance_leg=1 + i % 2, event="heelstrike",
                            hip_x=0.5 * i, detail="step %d" % i)
            msg.header.stamp.sec = 100 + i
            pub.publish(msg)
            i += 1
            time.sleep(0.1)
"""


def test_gait_event_travels_between_two_processes(domain_id):
    env = rosenv.ros_environment(domain_id=domain_id)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    want = 3
    popen = dict(env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                 stdin=subprocess.DEVNULL)
    listener = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(LISTENER), str(want), str(CHILD_TIMEOUT - 10)],
        **popen)
    talker = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(TALKER), str(CHILD_TIMEOUT)], **popen)
    try:
        out, err = listener.communicate(timeout=CHILD_TIMEOUT)
    finally:
        for proc in (listener, talker):
            if proc.poll() is None:
                proc.terminate()  # lets Fast DDS remove its shared-memory segments
            try:
                proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
    assert listener.returncode == 0, err
    got = json.loads(out)
    assert len(got) == want
    # Consecutive steps, every field as the talker set it for that step.
    first = got[0]["step_index"]
    for k, m in enumerate(got):
        i = first + k
        assert m == {"sec": 100 + i, "step_index": i, "stance_leg": 1 + i % 2,
                     "event": "heelstrike", "hip_x": 0.5 * i, "detail": f"step {i}"}


def test_mode_change_names_the_mode_machines_modes():
    """The message's MODE_* constants are the library's modes, so a bag's modes read
    back as ``uvg_ros.control.modes`` names them."""
    from uvg_ros.control import modes

    declared = {getattr(ModeChange, name) for name in dir(ModeChange)
                if name.startswith("MODE_")}
    assert declared == set(modes.MODES)
