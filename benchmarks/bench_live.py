"""Does the live view slow the control loop? Realtime runs with and without ``--live``.

    .venv/bin/python benchmarks/bench_live.py [--steps N] [--rounds R] [--no-client]
                                              [--control-period S]

Each round runs config/uvg.yaml through ``uvg-ros run`` in realtime mode (biped_sim
advances one 1 ms control period per wall tick, holding the newest command; a state
left unanswered by the next tick is a missed deadline), once without and once with
``--live`` on a free port, with a Foxglove WebSocket client (test/live_client.py)
subscribed to every channel unless ``--no-client``. ``--control-period`` replaces the
file's 1 ms: where a round trip takes longer than 1 ms (a loaded machine), nearly every
deadline is missed with or without the view, and only a longer period shows a
difference. Reported per run: missed
deadlines out of the control periods simulated, the recorder's lost joint states, the
status, and the CPU seconds the live view used (from /proc while it runs).

Not a test: numbers depend on the machine and its load; the two kinds of run
alternate so that a change of load hits both. Prints one JSON line last.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

from uvg_ros.ros import rosenv
from uvg_ros.ros.run_description import LIVE_HOST

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))  # the live-view tests' WebSocket client


def realtime_params(tmp: Path, period: float | None) -> Path:
    data = yaml.safe_load((REPO / "config" / "uvg.yaml").read_text())
    data["/**"]["ros__parameters"]["biped_file"] = str(REPO / "config" / "biped.yaml")
    data["biped_sim"]["ros__parameters"]["mode"] = "realtime"
    if period is not None:
        data["biped_sim"]["ros__parameters"]["control_period"] = float(period)
    path = tmp / "uvg_realtime.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind((LIVE_HOST, 0))
        return s.getsockname()[1]


def cpu_seconds(pid: int) -> float | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def one_run(params: Path, tmp: Path, steps: int, live: bool, client: bool, n: int,
            period: float) -> dict:
    bag = tmp / f"run{n}-{'live' if live else 'plain'}.mcap"
    port = free_port()
    cmd = [sys.executable, "-m", "uvg_ros.cli", "run", "--params", str(params), "--steps",
           str(steps), "--bag", str(bag), "--json"] + (["--live", str(port)] if live else [])
    domain = rosenv.free_domain_id()
    proc = subprocess.Popen(cmd, env=rosenv.ros_environment(domain_id=domain),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL)
    received, cpu = {}, {}

    def watch():
        pids = bag.with_suffix(".logs") / "pids.json"
        while proc.poll() is None:
            if pids.is_file():
                nodes = json.loads(pids.read_text())["nodes"]
                for name, pid in nodes.items():
                    seconds = cpu_seconds(pid)
                    if seconds is not None:
                        cpu[name] = seconds
            time.sleep(0.2)

    def view():
        from live_client import connect

        c = connect(LIVE_HOST, port, timeout=120.0)
        got = c.collect({"(until the run ends)"}, timeout=600.0)
        received.update({t: len(m) for t, m in got.items()})

    threads = [threading.Thread(target=watch, daemon=True)]
    if live and client:
        threads.append(threading.Thread(target=view, daemon=True))
    for t in threads:
        t.start()
    out, err = proc.communicate(timeout=1200)
    for t in threads:
        t.join(10)
    rosenv.release_domain_id(domain)
    s = json.loads(out.strip().splitlines()[-1]) if out.strip() else {"status": err[-500:]}
    periods = round(s.get("sim_time_s", 0.0) / period)
    return {"live": live, "status": s.get("status"), "steps": s.get("steps"),
            "control_periods": periods, "missed_deadlines": s.get("missed_deadlines"),
            "missed_fraction": (s.get("missed_deadlines", 0) / periods) if periods else None,
            "joint_states_lost": s.get("joint_states_lost"),
            "live_view_cpu_s": cpu.get("live_view"), "biped_sim_cpu_s": cpu.get("biped_sim"),
            "wall_time_s": s.get("wall_time_s"), "client_received": received or None}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--control-period", type=float, default=None, metavar="S",
                        help="biped_sim control_period (default: the file's, 0.001 s)")
    parser.add_argument("--no-client", action="store_true",
                        help="--live without a viewer connected")
    args = parser.parse_args(argv)
    rosenv.prepare_current_process()
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        params = realtime_params(Path(tmp), args.control_period)
        period = yaml.safe_load(params.read_text())["biped_sim"]["ros__parameters"][
            "control_period"]
        for n in range(args.rounds):
            for live in (False, True):
                r = one_run(params, Path(tmp), args.steps, live, not args.no_client, n,
                            period)
                runs.append(r)
                print(f"{'live ' if live else 'plain'}: {r['status']}, {r['steps']} steps, "
                      f"missed {r['missed_deadlines']} of {r['control_periods']} deadlines, "
                      f"lost {r['joint_states_lost']} joint states, live view CPU "
                      f"{r['live_view_cpu_s']} s", flush=True)
    totals = {}
    for live in (False, True):
        mine = [r for r in runs if r["live"] == live]
        missed = sum(r["missed_deadlines"] or 0 for r in mine)
        periods = sum(r["control_periods"] for r in mine)
        totals["live" if live else "plain"] = {
            "missed_deadlines": missed, "control_periods": periods,
            "missed_fraction": missed / periods if periods else None}
    print(json.dumps({"runs": runs, "totals": totals}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
