"""Start-up of the ROS graph: process start to the simulator's first state (not a test).

    .venv/bin/python benchmarks/bench_startup.py [--runs 8] [--params config/uvg.yaml]

Runs ``uvg-ros run --steps 1 --json`` ``--runs`` times with the stack's Fast DDS profile
(``uvg_ros/ros/fastdds_profile.xml``) and, alternating with them, as many times with
the same profile minus its participant section, so with Fast DDS's default
announcement period of 3 s. It prints each run's ``startup_s`` (biped_sim's process
start to its first state, which waits until every subscriber of its topics has
matched) and wall time, then the medians and maxima of both.

Why the announcement period: a participant that comes up after another has sent its
initial announcements can miss one of that participant's endpoints until the next
periodic announcement. Here the launcher's own listener came up first, and in half or
more of all runs its /gait_events reader matched only at that announcement: the first
state then came ~1 s late (3.6 s after process start instead of 2.5 s).

``--split`` adds each run's ``uvg-ros run --json`` wall split (start-up: command start
to biped_sim's start of the run; loop; teardown: the nodes stopped, the bag closed).
``--floor`` first times, ``--floor`` times each, what no cut of this package's code goes
below: the interpreter alone, ``import rclpy; rclpy.init()``, a bare node (init, a
node, a publisher, shutdown), and the import of each node process's module, wall and
CPU (user + system) medians: on 2 cores the nodes start together, so their CPU adds up.
``--only-stack`` skips the runs with Fast DDS's default profile.

Not a test: the figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

from uvg_ros.ros import rosenv

REPO = Path(__file__).resolve().parents[1]
NS = "http://www.eprosima.com"


def default_announcements_profile(folder: Path) -> Path:
    """The stack's profile without its participant section (Fast DDS's defaults)."""
    ET.register_namespace("", NS)
    tree = ET.parse(rosenv.FASTDDS_PROFILE)
    profiles = tree.getroot().find(f"{{{NS}}}profiles")
    for participant in profiles.findall(f"{{{NS}}}participant"):
        profiles.remove(participant)
    out = folder / "fastdds_default_announcements.xml"
    tree.write(out)
    return out


def one_run(params: Path, folder: Path, profile: Path, index: int) -> dict:
    env = dict(os.environ, FASTDDS_DEFAULT_PROFILES_FILE=str(profile))
    env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    bag = folder / f"run-{profile.stem}-{index}.mcap"
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "uvg_ros.cli", "run", "--params",
                           str(params), "--steps", "1", "--bag", str(bag), "--json",
                           "--quiet"], env=env, capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, timeout=300)
    wall = time.monotonic() - start
    try:
        summary = json.loads(done.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        raise RuntimeError(f"uvg-ros run failed: {done.stderr.strip()[-800:]}") from None
    return {"startup_s": summary.get("startup_s"), "wall_s": wall,
            "discovery_s": discovery_wait(bag.with_suffix(".logs") / "biped_sim.log"),
            "status": summary["status"],
            **{k: summary.get(k) for k in ("startup_wall_s", "loop_wall_s",
                                           "teardown_wall_s")}}


#: What the floor times: (name, Python code run by ``python -c``).
FLOOR = (("interpreter alone", "pass"),
         ("import rclpy; rclpy.init()", "import rclpy; rclpy.init()"),
         ("bare node", "import rclpy; from std_msgs.msg import String; rclpy.init(); "
          "n = rclpy.create_node('bare'); n.create_publisher(String, 'x', 1); "
          "n.destroy_node(); rclpy.shutdown()"),
         *((f"import nodes.{m}", f"import uvg_ros.ros.nodes.{m}")
           for m in ("biped_sim", "uvg_controller", "cot_monitor", "recorder",
                     "run_listener")))


def floor(times: int) -> None:
    """Print the wall and CPU medians of each of FLOOR, ``times`` runs each."""
    env = rosenv.ros_environment(domain_id=rosenv.free_domain_id())
    for name, code in FLOOR:
        walls, cpus = [], []
        for _ in range(times):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.monotonic()
            subprocess.run([sys.executable, "-c", code], env=env, check=True,
                           stdin=subprocess.DEVNULL, capture_output=True, timeout=120)
            walls.append(time.monotonic() - start)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        print(f"floor {name:<32} wall {statistics.median(walls):.2f} s, cpu "
              f"{statistics.median(cpus):.2f} s", flush=True)


def discovery_wait(log: Path) -> float:
    """s from biped_sim's node built (its '<mode> at <rate> Hz, slope ...' line) to its
    first state (the 'starting the run' line): the wait for its subscribers."""
    stamps: dict[str, float] = {}
    for line in log.read_text().splitlines():
        # rclpy's lines: [LEVEL] [stamp] [biped_sim]: text
        _level, _, rest = line.partition("] [")
        stamp_text, _, rest = rest.partition("] [biped_sim]: ")
        try:
            stamp, text = float(stamp_text), rest
        except ValueError:
            continue
        if " Hz, slope " in text:
            stamps.setdefault("built", stamp)
        elif text.startswith("starting the run"):
            stamps.setdefault("first", stamp)
    return stamps["first"] - stamps["built"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8, help="runs per profile")
    parser.add_argument("--params", type=Path, default=REPO / "config" / "uvg.yaml")
    parser.add_argument("--floor", type=int, default=0, metavar="N",
                        help="first time the floor, N runs each")
    parser.add_argument("--split", action="store_true", help="print each run's wall split")
    parser.add_argument("--only-stack", action="store_true",
                        help="no runs with Fast DDS's default profile")
    args = parser.parse_args(argv)
    if args.runs < 0:
        parser.error(f"--runs must be >= 0 (got {args.runs})")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if args.floor:
        floor(args.floor)
    if not args.runs:
        return 0
    results: dict[str, list[dict]] = {"stack": [], "fast_dds_default": []}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        profiles = {"stack": rosenv.FASTDDS_PROFILE}
        if not args.only_stack:
            profiles["fast_dds_default"] = default_announcements_profile(folder)
        else:
            del results["fast_dds_default"]
        for i in range(args.runs):
            for name, profile in profiles.items():
                r = one_run(args.params, folder, profile, i)
                results[name].append(r)
                print(f"run {i + 1}/{args.runs} {name:<17} first state "
                      f"{r['startup_s']:.2f} s (waiting for subscribers "
                      f"{r['discovery_s']:.2f} s), wall {r['wall_s']:.1f} s ({r['status']})"
                      + (f"; split: start-up {r['startup_wall_s']:.2f} s, loop "
                         f"{r['loop_wall_s']:.2f} s, teardown {r['teardown_wall_s']:.2f} s"
                         if args.split else ""), flush=True)
    for name, runs in results.items():
        startups = [r["startup_s"] for r in runs]
        walls = [r["wall_s"] for r in runs]
        waits = [r["discovery_s"] for r in runs]
        print(f"{name:<17} first state median {statistics.median(startups):.2f} s, max "
              f"{max(startups):.2f} s, over 3 s in {sum(s > 3.0 for s in startups)} of "
              f"{len(runs)}; waiting for subscribers median {statistics.median(waits):.2f} "
              f"s, over 0.5 s in {sum(w > 0.5 for w in waits)}; wall median "
              f"{statistics.median(walls):.1f} s")
        if args.split:
            print(f"{name:<17} split medians: start-up "
                  f"{statistics.median(r['startup_wall_s'] for r in runs):.2f} s, teardown "
                  f"{statistics.median(r['teardown_wall_s'] for r in runs):.2f} s")
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
