"""Throughput of the lockstep graph against a bare ROS 2 ping-pong, on this machine.

    .venv/bin/python benchmarks/bench_graph.py [--round-trips N] [--params FILE]

1. Ping-pong: this process publishes a sensor_msgs/JointState shaped like the
   simulator's (8 entries) and waits for an EffortCommand from an echo process before
   sending the next; round trips per wall second. That is the ceiling for any lockstep
   graph over Fast DDS with rclpy.
2. Lockstep run at 1 kHz control: the real nodes (biped_sim, cot_monitor, recorder and
   a controller) in separate processes; control steps per wall second, measured from
   the recorder's receive times of the first and last /joint_states. Without
   ``--params``: the compass-gait scenario of the graph tests (4 steps, ~2300 control
   periods; test/graph_support.py's stand-in UVG controller). With ``--params``: that
   parameter file through ``uvg-ros run`` (product controller).
3. The ratio of the two, and the recorder's lost messages (published per the
   simulator's counters minus recorded) for /joint_states, /applied_effort, /clock.

Not a test: numbers depend on the machine and its load. Prints one JSON line last.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from uvg_ros.ros import rosenv

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))  # the graph tests' scenario and stand-in controller

ECHO = r"""
import sys, rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from uvg_ros_msgs.msg import EffortCommand
from uvg_ros.model.names import MOTOR_NAMES
from uvg_ros.ros.nodes.common import qos
from uvg_ros.ros import topics
rclpy.init()
node = Node("bench_echo")
pub = node.create_publisher(EffortCommand, "/bench_pong", qos(topics.EFFORT_COMMAND))
def on_ping(msg):
    reply = EffortCommand(name=list(MOTOR_NAMES), effort=[0.0] * 4)
    reply.header.stamp = msg.header.stamp
    pub.publish(reply)
node.create_subscription(JointState, "/bench_ping", on_ping, qos(topics.JOINT_STATES))
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
"""


def ping_pong(env: dict, round_trips: int) -> float:
    """Round trips per second between this process and an echo process."""
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from uvg_ros_msgs.msg import EffortCommand

    from uvg_ros.ros import topics
    from uvg_ros.ros.nodes.common import qos

    echo = subprocess.Popen([sys.executable, "-c", ECHO], env=env, stdin=subprocess.DEVNULL)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        node = Node("bench_ping", context=context)
        got = []
        node.create_subscription(EffortCommand, "/bench_pong", lambda m: got.append(m),
                                 qos(topics.EFFORT_COMMAND))
        pub = node.create_publisher(JointState, "/bench_ping", qos(topics.JOINT_STATES))
        from rclpy.executors import SingleThreadedExecutor

        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        msg = JointState(name=[f"j{i}" for i in range(8)], position=[0.1] * 8,
                         velocity=[0.2] * 8, effort=[0.3] * 8)

        def one(k):
            msg.header.stamp.sec = k
            got.clear()
            pub.publish(msg)
            end = time.monotonic() + 0.5
            while not got and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            return bool(got)

        warm_end = time.monotonic() + 30
        while not one(0):  # discovery, then a few warm-up round trips
            if time.monotonic() > warm_end:
                raise RuntimeError("no echo within 30 s")
        for k in range(50):
            one(k)
        start = time.perf_counter()
        for k in range(round_trips):
            one(k)
        return round_trips / (time.perf_counter() - start)
    finally:
        rclpy.try_shutdown(context=context)
        echo.terminate()
        echo.wait(10)


def bag_throughput(bag: Path) -> dict:
    """Control steps per second and lost messages, from the recording alone."""
    from uvg_ros.ros.bag import BagReader

    reader = BagReader(bag)
    times = [m.log_time for m in reader.messages(["/joint_states"], decode=False)]
    final = [m.message for m in reader.messages(["/sim_status"])][-1]
    c = {k: int(v) for k, v in (kv.split("=") for kv in final.detail.split("; ")[-1].split())}
    counts = reader.info.counts
    return {"control_steps": c["applied"],
            "steps_per_s": (len(times) - 1) / ((times[-1] - times[0]) * 1e-9),
            "status": final.status,
            "lost": {"/joint_states": c["states"] + c["resends"] - counts["/joint_states"],
                     "/applied_effort": c["applied"] - counts["/applied_effort"],
                     "/clock": c["states"] - counts["/clock"]}}


def lockstep_stand_in(env: dict, tmp: Path) -> dict:
    from graph_support import COMPASS, Graph, compass_scenario, write_params

    _, q0, dq0, stance = compass_scenario()
    bag = tmp / "bench.mcap"
    params = write_params(tmp / "bench.yaml", COMPASS, q0, dq0, stance, bag,
                          control_period=0.001, steps=4, startup_timeout=60.0,
                          command_timeout=2.0,
                          wait_for_subscribers=["/joint_states=3", "/applied_effort=2",
                                                "/gait_events=2", "/sim_status=1", "/clock=1",
                                                "/biped_markers=1"])
    g = Graph(tmp, int(env["ROS_DOMAIN_ID"]))
    for name in ("recorder", "cot_monitor"):
        g.node(name, params)
    g.start("controller", [str(REPO / "test" / "graph_support.py")], params)
    g.node("biped_sim", params)
    g.wait("biped_sim", 600)
    for name in ("controller", "cot_monitor", "recorder"):  # the recorder last: it drains
        g.stop(name)
    return bag_throughput(bag)


def lockstep_launcher(env: dict, tmp: Path, params: Path) -> dict:
    bag = tmp / "bench.mcap"
    done = subprocess.run([sys.executable, "-m", "uvg_ros.cli", "run", "--params",
                           str(params), "--bag", str(bag), "--json"], env=env,
                          capture_output=True, text=True, stdin=subprocess.DEVNULL)
    if not bag.is_file():
        raise RuntimeError(f"uvg-ros run wrote no bag: {done.stderr.strip()}")
    return bag_throughput(bag)


def library_rate() -> float:
    """Control steps per second of the same scenario without ROS (sim.session.reference_run)."""
    from graph_support import compass_scenario, compass_uvg

    from uvg_ros.metrics.cot_stream import CotStream
    from uvg_ros.sim.session import SimSession, reference_run

    model, q0, dq0, stance = compass_scenario()
    session = SimSession(model, 0.0, 0.001, q0, dq0, stance, steps=4)
    start = time.perf_counter()
    reference_run(session, compass_uvg(model, 0.001), CotStream(model))
    return session.counters.commands_applied / (time.perf_counter() - start)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--round-trips", type=int, default=2000)
    parser.add_argument("--params", type=Path, help="run this file via uvg-ros run")
    args = parser.parse_args(argv)
    domain = rosenv.free_domain_id()
    env = rosenv.ros_environment(domain_id=domain)
    rosenv.prepare_current_process()
    with tempfile.TemporaryDirectory() as tmp:
        rate = ping_pong(env, args.round_trips)
        print(f"ping-pong: {rate:.0f} round trips/s (JointState out, EffortCommand back)")
        run = (lockstep_launcher(env, Path(tmp), args.params) if args.params
               else lockstep_stand_in(env, Path(tmp)))
    library = library_rate() if not args.params else None
    if library:
        print(f"library alone, same scenario in one process: {library:.0f} control steps/s")
    ratio = run["steps_per_s"] / rate
    print(f"lockstep at 1 kHz control: {run['steps_per_s']:.0f} control steps/s "
          f"({run['control_steps']} steps, status {run['status']}), "
          f"{ratio:.2f} of the ping-pong rate; {run['steps_per_s'] / 1000:.2f}x real time")
    print(f"recorder lost messages: {run['lost']}")
    print(json.dumps({"ping_pong_per_s": rate, **run, "ratio": ratio,
                      "library_steps_per_s": library}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
