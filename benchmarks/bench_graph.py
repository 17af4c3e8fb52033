"""The ROS graph against a bare ping-pong of the same messages, in the same run.

    .venv/bin/python benchmarks/bench_graph.py [--rates 1000 500 250] [--steps 10]
        [--layouts separate composed] [--params config/uvg.yaml] [--ticks 3000]
        [--round-trips 5000] [--executor events|single_threaded] [--skip-lockstep]
        [--skip-realtime] [--repeats N] [--lockstep-runs N]

For each layout (``separate``: simulator and controller in a process each, as deployed;
``composed``: both on one executor in one process) and control rate:

1. Bare ping-pong: a pinger publishes a uvg_ros_msgs/BipedState as the simulator sends
   it (the CDR bytes of its fixed layout, ``nodes.wire.state_template``; the echo
   reads it and answers through raw subscriptions and layouts, as the controller does:
   the floor gets the stack's message path) on the realtime tick schedule the
   simulator uses (``graph.loop_protocol.TickSchedule``, a steady-clock timer), an echo node
   answers each with an EffortCommand like the controller's; the same deadline rule
   as biped_sim (the reply to a ping must be in when the next tick runs), the same
   QoS, executor and scheduling (SCHED_FIFO at the file's biped_sim
   ``realtime_priority``, as the stack's loop gets it), in the same process layout.
   Nothing else runs: that is the floor of Python nodes over Fast DDS on this machine
   at that moment.
2. The stack: ``uvg-ros run --mode realtime`` of the parameter file at that rate for
   ``--steps`` steps (simulator, controller, COT monitor, recorder), its missed
   deadlines, overruns and tick jitter from the run's JSON, and where biped_sim's time
   went per period (its log's ``time per period`` line: simulation step, building and
   publishing the state, taking commands, the other messages).
3. The stack's misses against the ping-pong's: the bound asked of the stack is
   ``stack <= 1.5 x ping-pong + 0.2 percentage points``.

Then lockstep: the bare ping-pong as fast as it goes (two processes, next ping on each
reply) against ``uvg-ros run --mode lockstep`` at the first rate (control steps per wall
second from the recorder's receive times of the first and last /biped_state_batch):
``--lockstep-runs`` runs of the stack (3), each between two ping-pongs and compared
with their mean, and the median of those ratios (goal >= 0.5); the
composed layout's lockstep run against the same ping-pong (when ``--layouts`` has
it), the same ping-pong with two passive readers niced like the COT monitor and the
recorder (the pinger also sends its pings in batches of 10 as biped_sim sends
/biped_state_batch; one reader takes the batches and the pongs, one the batches: what
the stack's layout costs the loop before any of its work), and the COT of lockstep and
realtime at the last rate.

Not a test: numbers depend on the machine and its load. Prints one JSON line last.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from uvg_ros.ros import rosenv

REPO = Path(__file__).resolve().parents[1]
PING, PONG, BATCH = "/bench_ping", "/bench_pong", "/bench_batch"
#: The echo's controller label (its replies' shape).
ECHO_LABEL = "echo"
#: Pings per batch of the passive readers' topic (config/uvg.yaml's state_batch default).
READER_BATCH = 10


# --------------------------------------------------------------------------- ping-pong
# The node's class is the complexity: it is defined here, in the function, so that
# rclpy and the messages are imported only in the role's own process.
def _ping_node(context, period: float, ticks: int, names: list[str],  # noqa: C901
               lockstep: bool, readers: int = 0):
    """The pinger: a node whose ``result()`` is the run's figures once ``done``. Its pings
    are the simulator's /biped_state as biped_sim sends them (CDR bytes of its fixed
    layout), and it reads the pongs through raw subscriptions and layouts, as the stack
    does. With ``readers``, it also sends every ping once more in batches of
    READER_BATCH on BATCH (as biped_sim sends /biped_state_batch) and waits for that
    many readers of them."""
    from rclpy.node import Node
    from uvg_ros_msgs.msg import BipedState, BipedStateBatch, EffortCommand

    from uvg_ros.ros import topics
    from uvg_ros.ros.fixed_layout import FixedLayout
    from uvg_ros.ros.graph.loop_protocol import Samples, TickSchedule
    from uvg_ros.ros.nodes.common import qos, steady_timer, take_queued
    from uvg_ros.ros.nodes.wire import (
        COMMAND_FIELDS,
        STATE_FIELDS,
        LayoutReader,
        command_template,
        state_template,
    )

    class Pinger(Node):
        def __init__(self):
            super().__init__("bench_ping", context=context)
            self.pub = self.create_publisher(BipedState, PING, qos(topics.BIPED_STATE))
            self.pub_batch = self.create_publisher(BipedStateBatch, BATCH,
                                                   qos(topics.BIPED_STATE_BATCH))
            self.sub = self.create_subscription(EffortCommand, PONG, self.on_pong,
                                                qos(topics.EFFORT_COMMAND), raw=True)
            self.wire = FixedLayout(state_template(len(names)), STATE_FIELDS)
            self.wire_sec = self.wire.view("header.stamp.sec")
            self.pongs = LayoutReader(EffortCommand, COMMAND_FIELDS)
            self.pongs.learn(command_template(ECHO_LABEL))
            self.batch: list = []
            self.schedule = TickSchedule(period)
            self.latency = Samples()
            self.publish_time = Samples()
            self.seq, self.answered, self.missed = 0, -1, 0
            self.sent_at: dict[int, float] = {}  # recent pings' send times, by seq
            self.started = self.finished_at = 0.0
            self.done = False
            self.warm = self.create_timer(0.05, self.discover)

        def discover(self):  # until the echo answers and every reader listens
            if self.answered >= 0 and self.pub_batch.get_subscription_count() >= readers:
                self.destroy_timer(self.warm)
                self.seq = self.answered = 0
                self.sent_at.clear()
                self.started = time.monotonic()
                if lockstep:
                    self.ping()
                else:
                    self.schedule.start()
                    self.timer = steady_timer(self, period, self.on_tick)
                    self.on_tick_first()
            else:
                self.ping()

        def ping(self):
            self.seq += 1
            self.wire_sec[0] = self.seq
            began = time.perf_counter()
            self.pub.publish(self.wire.bytes())
            self.publish_time.add(time.perf_counter() - began)
            self.sent_at[self.seq] = time.monotonic()
            if len(self.sent_at) > 16:
                del self.sent_at[next(iter(self.sent_at))]
            if readers and self.started:  # a message per ping, as biped_sim fills one
                n = len(names)
                msg = BipedState(name=names, position=[0.1] * n, velocity=[0.2] * n,
                                 stance_leg=1)
                msg.header.stamp.sec = self.seq
                self.batch.append(msg)
                if len(self.batch) >= READER_BATCH:
                    self.pub_batch.publish(BipedStateBatch(states=self.batch))
                    self.batch = []

        def on_tick_first(self):
            self.ping()

        def on_tick(self):  # biped_sim's on_tick without the simulation
            self.schedule.tick()
            if self.answered != self.seq:
                take_queued(self.sub, lambda msg, _info: self.on_pong(msg))
            if self.answered != self.seq:
                self.missed += 1
            if self.seq >= ticks:
                self.finish()
                return
            self.ping()

        def on_pong(self, data):
            now = time.monotonic()
            layout, msg = self.pongs.read(data)
            seq = LayoutReader.stamp(layout, data)[0] if layout else msg.header.stamp.sec
            sent = self.sent_at.pop(seq, None)
            if sent is not None and self.started:  # a late pong too, as biped_sim times
                self.latency.add(now - sent)       # a reply after the next state
            if seq == self.seq and self.answered != seq:
                self.answered = seq
                if lockstep and self.started:
                    if self.seq >= ticks:
                        self.finish()
                    else:
                        self.ping()

        def finish(self):
            if not self.done:
                self.done, self.finished_at = True, time.monotonic()

        def result(self) -> dict:
            wall = self.finished_at - self.started
            out = {"ticks": self.seq, "wall_s": wall,
                   "publish_p50_us": self.publish_time.percentile_us(50),
                   "publish_p99_us": self.publish_time.percentile_us(99),
                   "reply_p50_us": self.latency.percentile_us(50),
                   "reply_p99_us": self.latency.percentile_us(99)}
            if lockstep:
                out["round_trips_per_s"] = self.seq / wall
            else:
                out.update(missed=self.missed, missed_fraction=self.missed / self.seq,
                           late_replies=self.latency.count_above(period),
                           overruns=self.schedule.overruns,
                           jitter_p50_us=self.schedule.lateness.percentile_us(50),
                           jitter_p99_us=self.schedule.lateness.percentile_us(99))
            return out

    return Pinger()


def _echo_node(context, names: list[str]):
    """The echo: answers each ping with an EffortCommand echoing its stamp, the
    controller's message path (raw subscription and layouts, bytes out) without a law."""
    from rclpy.node import Node
    from uvg_ros_msgs.msg import BipedState, EffortCommand

    from uvg_ros.ros import topics
    from uvg_ros.ros.fixed_layout import FixedLayout
    from uvg_ros.ros.nodes.common import qos
    from uvg_ros.ros.nodes.wire import (
        COMMAND_FIELDS,
        STATE_FIELDS,
        LayoutReader,
        command_template,
        state_template,
    )

    class Echo(Node):
        def __init__(self):
            super().__init__("bench_echo", context=context)
            self.pub = self.create_publisher(EffortCommand, PONG, qos(topics.EFFORT_COMMAND))
            self.pings = LayoutReader(BipedState, STATE_FIELDS)
            self.pings.learn(state_template(len(names)))
            self.reply = FixedLayout(command_template(ECHO_LABEL), COMMAND_FIELDS)
            self.stamp = (self.reply.view("header.stamp.sec"),
                          self.reply.view("header.stamp.nanosec"))
            self.create_subscription(BipedState, PING, self.on_ping, qos(topics.BIPED_STATE),
                                     raw=True)

        def on_ping(self, data):
            layout, msg = self.pings.read(data)
            sec, nanosec = (LayoutReader.stamp(layout, data) if layout else
                            (msg.header.stamp.sec, msg.header.stamp.nanosec))
            self.stamp[0][0], self.stamp[1][0] = sec, nanosec
            self.pub.publish(self.reply.bytes())

    return Echo()


def _listener_node(context, topics_heard: str):
    """A passive reader of the ping-pong like the stack's bookkeeping: ``both`` takes the
    pings' batches and the pongs (as the recorder takes /biped_state_batch and the
    commands), ``ping`` the batches only (as the COT monitor takes the states)."""
    from rclpy.node import Node
    from uvg_ros_msgs.msg import BipedStateBatch, EffortCommand

    from uvg_ros.ros import topics
    from uvg_ros.ros.nodes.common import qos

    class Listener(Node):
        def __init__(self):
            super().__init__(f"bench_listener_{topics_heard}", context=context)
            self.heard = 0
            self.create_subscription(BipedStateBatch, BATCH, self.on_message,
                                     qos(topics.BIPED_STATE_BATCH))
            if topics_heard == "both":
                self.create_subscription(EffortCommand, PONG, self.on_message,
                                         qos(topics.EFFORT_COMMAND))

        def on_message(self, msg):
            self.heard += 1

    return Listener()


def role_main(args) -> int:
    """One process of the ping-pong: ``ping``, ``echo``, ``both`` (composed) or a
    ``listen-both`` / ``listen-ping`` reader."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from uvg_ros.ros.nodes.process import make_executor, spin_slice
    from uvg_ros.ros.nodes.scheduling import apply_realtime_priority, apply_sched_slice

    rclpy.init()
    nodes = []
    if args.role in ("ping", "both"):
        nodes.append(_ping_node(None, args.period, args.ticks, args.names.split(","),
                                args.lockstep, args.readers))
    if args.role in ("echo", "both"):
        nodes.append(_echo_node(None, args.names.split(",")))
    if args.role.startswith("listen-"):
        nodes.append(_listener_node(None, args.role.removeprefix("listen-")))
    if args.role in ("ping", "echo", "both"):  # the loop's processes, as the stack's
        def warn(line):
            print(line, file=sys.stderr)
        if not apply_realtime_priority(args.priority, warn):
            apply_sched_slice(args.slice_us, warn)
    executor = make_executor(args.executor)
    for node in nodes:
        executor.add_node(node)
    pinger = nodes[0] if args.role in ("ping", "both") else None
    end = time.monotonic() + 600
    try:
        while time.monotonic() < end and not (pinger and pinger.done):
            spin_slice(executor)  # the stack's run loop (nodes.process.run)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # the echo's end: SIGINT from the bench
    if pinger is not None:
        print(json.dumps(pinger.result()), flush=True)
    rclpy.try_shutdown()
    return 0


def ping_pong(env: dict, layout: str, period: float, ticks: int, names: list[str],
              executor: str, lockstep: bool = False, listeners: bool = False,
              priority: int = 0, slice_us: int = 0) -> dict:
    """Run the bare ping-pong in ``layout`` and return the pinger's figures;
    ``listeners``: with two passive readers in processes of their own, niced like the
    stack's bookkeeping (run_description.BOOKKEEPING_NICE): the recorder's and the COT
    monitor's share of the layout, without their work; ``priority``: the pinger and
    the echo under SCHED_FIFO at it, as the stack's loop (its realtime_priority), or
    else ``slice_us`` scheduler slices (its sched_slice_us)."""
    from uvg_ros.ros.run_description import BOOKKEEPING_NICE

    base = [sys.executable, __file__, "--period", str(period), "--ticks", str(ticks),
            "--names", ",".join(names), "--executor", executor, "--priority", str(priority),
            "--slice-us", str(slice_us),
            "--readers", str(2 if listeners else 0)] + (["--lockstep"] if lockstep else [])
    echo = None
    # (stderr too: a reader still starting when the pinger is done is stopped mid-import)
    readers = [subprocess.Popen(base + ["--role", role], env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                preexec_fn=lambda: os.nice(BOOKKEEPING_NICE))
               for role in (("listen-both", "listen-ping") if listeners else ())]
    if layout == "separate":
        echo = subprocess.Popen(base + ["--role", "echo"], env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL)
    try:
        done = subprocess.run(base + ["--role", "ping" if echo else "both"], env=env,
                              capture_output=True, text=True, stdin=subprocess.DEVNULL,
                              timeout=900)
    finally:
        for proc in ([echo] if echo is not None else []) + readers:
            proc.send_signal(2)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
    if done.returncode != 0 or not done.stdout.strip():
        raise RuntimeError(f"ping-pong failed: {done.stderr.strip()[-500:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------- the stack
def run_params(base: Path, tmp: Path, rate: float, executor: str) -> Path:
    """``base`` with biped_sim's control period 1/``rate`` and the executor set."""
    data = yaml.safe_load(base.read_text())
    data["biped_sim"]["ros__parameters"]["control_period"] = 1.0 / rate
    data["/**"]["ros__parameters"]["executor"] = executor
    for key in ("biped_file", "trajectory_file"):
        for section in data.values():
            value = (section.get("ros__parameters") or {}).get(key)
            if isinstance(value, str) and not Path(value).is_absolute():
                section["ros__parameters"][key] = str((base.parent / value).resolve())
    path = tmp / f"{base.stem}-{rate:g}hz.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def print_repeats(rows: list[dict]):
    """Per layout and rate, the pairs' missed fractions and bounds: medians, ranges and
    how many pairs were within their bound."""
    for key in dict.fromkeys((r["layout"], r["rate_hz"]) for r in rows):
        pairs = [r for r in rows if (r["layout"], r["rate_hz"]) == key]
        missed = sorted(r["stack_missed_fraction"] for r in pairs)
        bounds = sorted(r["bound"] for r in pairs)
        within = sum(r["within_bound"] for r in pairs)
        print(f"{key[0]} {key[1]:g} Hz over {len(pairs)} pairs: stack missed median "
              f"{pct(statistics.median(missed))} ({pct(missed[0])}-{pct(missed[-1])}), "
              f"bound median {pct(statistics.median(bounds))}; within in {within} of "
              f"{len(pairs)}", flush=True)


_RUN_NUMBERS = itertools.count()


def stack(env: dict, params: Path, tmp: Path, mode: str, layout: str, steps: int) -> dict:
    """``uvg-ros run --json`` of ``params``; its summary plus biped_sim's time split."""
    # A bag of its own per run: repeats of a case must not reuse one (uvg-ros run
    # refuses a bag that holds a recording).
    bag = tmp / f"{params.stem}-{mode}-{layout}-{next(_RUN_NUMBERS)}.mcap"
    cmd = [sys.executable, "-m", "uvg_ros.cli", "run", "--params", str(params), "--steps",
           str(steps), "--mode", mode, "--compose" if layout == "composed" else "--no-compose",
           "--bag", str(bag), "--json"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, timeout=1800)
    try:
        summary = json.loads(done.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        raise RuntimeError(f"uvg-ros run failed: {done.stderr.strip()[-800:]}") from None
    log = bag.with_suffix(".logs") / "biped_sim.log"
    split = ""
    for line in log.read_text(errors="replace").splitlines():
        if "time per period (us): " in line:
            split = line.split("time per period (us): ")[1]
    summary["time_per_period_us"] = split
    if bag.is_file() and summary["status"] in ("done", "failed"):
        summary.update(bag_throughput(bag))
    return summary


def bag_throughput(bag: Path) -> dict:
    """Control steps per wall second, from the recorder's receive times."""
    from uvg_ros.ros.bag import BagReader

    batches = [(m.log_time, len(m.message.states))
               for m in BagReader(bag).messages(["/biped_state_batch"])]
    # the states after the first batch, over the time from its receipt to the last's
    states = sum(n for _, n in batches[1:])
    return {"steps_per_s": states / ((batches[-1][0] - batches[0][0]) * 1e-9)}


def state_names(params: Path) -> list[str]:
    """The names of the simulator's BipedState for the file's design."""
    from uvg_ros.model import params as biped_params
    from uvg_ros.model.equations import BipedModel
    from uvg_ros.model.names import coordinate_names
    from uvg_ros.ros.run_description import describe_run

    model = BipedModel(biped_params.load(describe_run(params).biped_file))
    return list(coordinate_names(model.n))


def loop_scheduling(params: Path) -> tuple[int, int]:
    """biped_sim's realtime_priority (its SCHED_FIFO priority in realtime) and
    sched_slice_us (its slice without FIFO) in the file."""
    from uvg_ros.ros.run_description import describe_run

    values = describe_run(params).run_file.values["biped_sim"]
    return int(values["realtime_priority"]), int(values["sched_slice_us"])


def pct(x: float) -> str:
    return f"{100 * x:.2f} %"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", type=float, nargs="+", default=[1000.0, 500.0, 250.0])
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--layouts", nargs="+", default=["separate", "composed"],
                        choices=["separate", "composed"])
    parser.add_argument("--params", type=Path, default=REPO / "config" / "uvg.yaml")
    parser.add_argument("--ticks", type=int, default=3000, help="ping-pong ticks per case")
    parser.add_argument("--round-trips", type=int, default=5000,
                        help="round trips of each lockstep ping-pong")
    parser.add_argument("--executor", default="events", choices=["events", "single_threaded"])
    parser.add_argument("--skip-lockstep", action="store_true")
    parser.add_argument("--skip-realtime", action="store_true")
    parser.add_argument("--lockstep-runs", type=int, default=3,
                        help="lockstep runs of the stack, each between two ping-pongs; the "
                             "figure is their median ratio")
    parser.add_argument("--repeats", type=int, default=1,
                        help="realtime pairs (ping-pong, then the stack) per layout and rate; "
                             "with more than one, a summary of them (the machine's speed "
                             "drifts over minutes: one pair can mislead either way)")
    # one process of the ping-pong (internal)
    parser.add_argument("--role", choices=["ping", "echo", "both", "listen-both", "listen-ping"],
                        help=argparse.SUPPRESS)
    parser.add_argument("--period", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--names", help=argparse.SUPPRESS)
    parser.add_argument("--lockstep", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--readers", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--priority", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--slice-us", type=int, default=0, help=argparse.SUPPRESS)
    return parser


@dataclass
class Case:
    """What every case of one bench run shares."""

    args: argparse.Namespace
    env: dict
    names: list
    priority: int
    slice_us: int
    tmp: Path


#: The stack's figures a realtime case keeps.
STACK_KEYS = ("status", "problems", "detail", "steps", "cot", "missed_deadlines",
              "realtime_priority", "node_priorities", "deadlines", "overruns", "late_replies",
              "tick_jitter_p50_s", "tick_jitter_p99_s", "reply_latency_p50_s",
              "reply_latency_p99_s", "wall_time_s", "sim_time_s", "time_per_period_us")


def _us(x) -> str:
    return "n/a" if x is None else f"{1e6 * x:.0f} us"


def realtime_case(c: Case, layout: str, rate: float, repeat: int) -> dict:
    """One realtime pair at ``rate``: the bare ping-pong, then the stack; printed."""
    bare = ping_pong(c.env, layout, 1.0 / rate, c.args.ticks, c.names, c.args.executor,
                     priority=c.priority, slice_us=c.slice_us)
    run = stack(c.env, run_params(c.args.params, c.tmp, rate, c.args.executor), c.tmp,
                "realtime", layout, c.args.steps)
    frac = run["missed_deadlines"] / max(run.get("deadlines") or 0, 1)
    bound = 1.5 * bare["missed_fraction"] + 0.002
    print(f"{layout} {rate:g} Hz: ping-pong missed {bare['missed']} of "
          f"{bare['ticks']} ({pct(bare['missed_fraction'])}), reply p50 "
          f"{bare['reply_p50_us']} us p99 {bare['reply_p99_us']} us, jitter "
          f"p50 {bare['jitter_p50_us']} us p99 {bare['jitter_p99_us']} us, "
          f"{bare['overruns']} overruns", flush=True)
    print(f"  stack: {run['status']} ({run.get('detail')}), "
          f"{run['steps']} steps, missed {run['missed_deadlines']} of "
          f"{run.get('deadlines')} ({pct(frac)}; bound {pct(bound)}: "
          f"{'within' if frac <= bound else 'OVER'}), {run.get('overruns')} "
          f"overruns, jitter p50 {_us(run.get('tick_jitter_p50_s'))} p99 "
          f"{_us(run.get('tick_jitter_p99_s'))}, reply p50 "
          f"{_us(run.get('reply_latency_p50_s'))} p99 {_us(run.get('reply_latency_p99_s'))}, "
          f"COT {run['cot']:.5f}, {run['sim_time_s']:.2f} s simulated in "
          f"{run['wall_time_s']:.1f} s wall", flush=True)
    print(f"  biped_sim time per period (us): {run['time_per_period_us']}", flush=True)
    for problem in run.get("problems") or []:
        print(f"  problem: {problem}", flush=True)
    return {"layout": layout, "rate_hz": rate, "repeat": repeat, "ping_pong": bare,
            "stack": {k: run.get(k) for k in STACK_KEYS}, "stack_missed_fraction": frac,
            "bound": bound, "within_bound": frac <= bound}


def _lockstep_ping_pong(c: Case, listeners: bool = False) -> dict:
    return ping_pong(c.env, "separate", 0.0, c.args.round_trips, c.names, c.args.executor,
                     lockstep=True, listeners=listeners, slice_us=c.slice_us)


def _lockstep_stack(c: Case, rate: float, layout: str = "separate") -> dict:
    return stack(c.env, run_params(c.args.params, c.tmp, rate, c.args.executor), c.tmp,
                 "lockstep", layout, c.args.steps)


def lockstep_runs(c: Case, rate: float) -> tuple[list, list, list]:
    """``--lockstep-runs`` stack runs, each between two ping-pongs, and each one's ratio
    to the mean of the two: one short ping-pong can move by up to 30 % from one run to
    the next (the machine's speed drifts), which alone moves the ratio by as much."""
    brackets = [_lockstep_ping_pong(c)]
    runs, ratios = [], []
    for k in range(c.args.lockstep_runs):
        one = _lockstep_stack(c, rate)
        brackets.append(_lockstep_ping_pong(c))
        floor = statistics.mean(b["round_trips_per_s"] for b in brackets[-2:])
        runs.append(one)
        ratios.append(one.get("steps_per_s", 0.0) / floor)
        print(f"lockstep {rate:g} Hz (separate), run {k + 1} of "
              f"{c.args.lockstep_runs}: ping-pong {floor:.0f} round trips/s (before "
              f"{brackets[-2]['round_trips_per_s']:.0f}, after "
              f"{brackets[-1]['round_trips_per_s']:.0f}); stack "
              f"{one.get('steps_per_s', 0):.0f} control steps/s, ratio "
              f"{ratios[-1]:.3f}; {one['status']}, {one['sim_time_s']:.2f} s "
              f"simulated in {one['wall_time_s']:.1f} s wall", flush=True)
    return brackets, runs, ratios


def lockstep_case(c: Case, rate: float) -> tuple[dict, dict]:
    """The lockstep figure (the median ratio of ``lockstep_runs``), against the bare and
    the listened ping-pong; printed. Returns it and the median run."""
    brackets, runs, ratios = lockstep_runs(c, rate)
    ratio = statistics.median(ratios)
    run = runs[min(range(len(runs)), key=lambda i: abs(ratios[i] - ratio))]
    bare = dict(brackets[0], round_trips_per_s=statistics.median(
        b["round_trips_per_s"] for b in brackets))
    heard = _lockstep_ping_pong(c, listeners=True)
    ratio_heard = run.get("steps_per_s", 0.0) / heard["round_trips_per_s"]
    print(f"lockstep {rate:g} Hz (separate): median ratio {ratio:.3f} of "
          f"{len(ratios)} runs ({', '.join(f'{r:.3f}' for r in ratios)}; goal >= "
          f"0.5); ping-pong median {bare['round_trips_per_s']:.0f} round trips/s "
          f"(p50 {bare['reply_p50_us']} us), the median run's stack "
          f"{run.get('steps_per_s', 0):.0f} control steps/s", flush=True)
    print(f"  ping-pong with the stack's two passive readers: "
          f"{heard['round_trips_per_s']:.0f} round trips/s (p50 "
          f"{heard['reply_p50_us']} us); stack / that {ratio_heard:.2f}", flush=True)
    print(f"  biped_sim time per period (us): {run['time_per_period_us']}", flush=True)
    figure = {"rate_hz": rate, "ping_pong_per_s": bare["round_trips_per_s"],
              "ping_pong": bare,
              "ping_pong_brackets_per_s": [b["round_trips_per_s"] for b in brackets],
              "ratios": ratios, "steps_per_s_runs": [r.get("steps_per_s") for r in runs],
              "ping_pong_with_listeners_per_s": heard["round_trips_per_s"],
              "ratio_to_listened_ping_pong": ratio_heard, "status": run["status"],
              "cot": run["cot"], "steps_per_s": run.get("steps_per_s"), "ratio": ratio,
              "wall_time_s": run["wall_time_s"], "sim_time_s": run["sim_time_s"],
              "time_per_period_us": run["time_per_period_us"]}
    if "composed" in c.args.layouts:
        # what composition buys in lockstep, against the same two-process floor
        one = _lockstep_stack(c, rate, "composed")
        figure["composed"] = {
            "status": one["status"], "steps_per_s": one.get("steps_per_s"),
            "ratio": one.get("steps_per_s", 0.0) / bare["round_trips_per_s"],
            "wall_time_s": one["wall_time_s"], "sim_time_s": one["sim_time_s"]}
        print(f"lockstep {rate:g} Hz (composed): stack "
              f"{one.get('steps_per_s', 0):.0f} control steps/s, ratio "
              f"{figure['composed']['ratio']:.2f} to the two-process "
              f"ping-pong; {one['status']}, {one['sim_time_s']:.2f} s simulated in "
              f"{one['wall_time_s']:.1f} s wall", flush=True)
    return figure, run


def compare_cot(c: Case, realtime: list, lockstep_run: dict | None, rate: float):
    """The realtime runs' COT at the slowest rate against a lockstep run's."""
    slow = c.args.rates[-1]
    rows = [r for r in realtime if r["rate_hz"] == slow]
    if not rows:
        return
    locked = lockstep_run if lockstep_run is not None and slow == rate else \
        _lockstep_stack(c, slow)
    for r in rows:
        diff = r["stack"]["cot"] / locked["cot"] - 1.0
        r["cot_vs_lockstep"] = diff
        print(f"COT at {slow:g} Hz: lockstep {locked['cot']:.5f}, realtime "
              f"{r['layout']} {r['stack']['cot']:.5f} ({100 * diff:+.3f} %)")


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.role:
        return role_main(args)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1 (got {args.repeats})")
    if args.lockstep_runs < 1:
        parser.error(f"--lockstep-runs must be >= 1 (got {args.lockstep_runs})")

    rosenv.prepare_current_process()
    domain = rosenv.free_domain_id()
    env = rosenv.ros_environment(domain_id=domain)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    priority, slice_us = loop_scheduling(args.params)
    results: dict = {"realtime": [], "executor": args.executor, "realtime_priority": priority,
                     "sched_slice_us": slice_us}
    print(f"realtime cases: simulator and controller (and the ping-pong's pinger and echo) "
          f"at SCHED_FIFO priority {priority} (the file's realtime_priority; 0: none); "
          f"lockstep: at {slice_us} us scheduler slices (sched_slice_us; 0: the kernel's)",
          flush=True)
    with tempfile.TemporaryDirectory() as tmp_name:
        c = Case(args, env, state_names(args.params), priority, slice_us, Path(tmp_name))
        if not args.skip_realtime:
            results["realtime"] = [realtime_case(c, layout, rate, repeat)
                                   for layout in args.layouts for rate in args.rates
                                   for repeat in range(args.repeats)]
        if args.repeats > 1:
            print_repeats(results["realtime"])
        if not args.skip_lockstep:
            rate = args.rates[0]
            results["lockstep"], run = lockstep_case(c, rate)
            compare_cot(c, results["realtime"], run, rate)
    rosenv.release_domain_id(domain)
    rosenv.remove_dead_shm_segments()  # the ping-pongs' and the runs' (see rosenv)
    print(json.dumps(results))
    return 0

if __name__ == "__main__":
    sys.exit(main())
