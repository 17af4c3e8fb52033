"""Wall time of one TOPT speed, both objectives, as ``uvg-ros topt`` runs it (the
multi-start, the cap schedule's search, both passes, the self-check against UVG's step
where UVG walks at that speed): per speed and objective the whole command's wall time,
J, eq. 25 open loop and the plan's clearance, with the machine's load beside them.

    .venv/bin/python benchmarks/bench_topt.py [--params config/biped.yaml]
        [--speeds 0.3] [--objectives effort,cot] [--clearance 0.0001]
        [--reference FILE.jsonl]

The default floor is the benchmark's (``benchmark.settings.DEFAULT_CLEARANCE_M``).
``--reference`` compares with an earlier run's JSON lines (one per speed and objective,
as this script prints them with ``--json``; docs/perf/topt_speed_before.jsonl holds the
figures of the code before the cap schedule became an NLP parameter): wall time, J and
COT before against after. The figures depend on the machine's load (printed): compare
ratios measured in one run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: The benchmark's clearance floor (m), as benchmark.settings.DEFAULT_CLEARANCE_M
#: (read from there when the package imports)
try:
    from uvg_ros.benchmark.settings import DEFAULT_CLEARANCE_M
except ImportError:  # run without the package installed: the value it has
    DEFAULT_CLEARANCE_M = 1e-4


def one_speed(params: str, speed: float, objective: str, clearance: float) -> dict:
    """`uvg-ros topt --speed V --objective O --clearance M --json`, timed."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "uvg_ros.cli", "topt", "--params", params,
               "--speed", str(speed), "--objective", objective, "--clearance",
               str(clearance), "-o", str(Path(tmp) / "t.json"), "--json", "--no-check"]
        load_before = os.getloadavg()[0]
        start = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL)
        wall = time.perf_counter() - start
    row = {"speed": speed, "objective": objective, "clearance_m": clearance,
           "wall_s": wall, "load_1min": [load_before, os.getloadavg()[0]],
           "exit": done.returncode}
    lines = done.stdout.strip().splitlines()
    if lines:
        out = json.loads(lines[-1])
        row.update({key: out.get(key) for key in
                    ("status", "cost", "cot_open_loop", "cot_objective",
                     "min_clearance_m", "energy_audit_residual", "step_period_s",
                     "cost_uvg", "cot_uvg_step", "uvg_step_feasible")})
        row["ipopt_s"] = sum(out.get("solve_time_s", []))
    else:
        row["error"] = done.stderr.strip().splitlines()[-1:]
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=str(REPO / "config" / "biped.yaml"))
    parser.add_argument("--speeds", default="0.3")
    parser.add_argument("--objectives", default="effort,cot")
    parser.add_argument("--clearance", type=float, default=DEFAULT_CLEARANCE_M)
    parser.add_argument("--reference", help="JSON lines of an earlier run to compare")
    parser.add_argument("--json", action="store_true", help="one JSON line per row")
    args = parser.parse_args(argv)
    before = {}
    if args.reference:
        for line in Path(args.reference).read_text().splitlines():
            r = json.loads(line)
            before[(r["speed"], r["objective"])] = r
    print(f"{os.cpu_count()} cores; TOPT per speed (whole command, both passes, "
          "multi-start, schedule search)", file=sys.stderr)
    for speed in (float(v) for v in args.speeds.split(",")):
        for objective in args.objectives.split(","):
            row = one_speed(args.params, speed, objective, args.clearance)
            if args.json:
                print(json.dumps(row), flush=True)
                continue
            old = before.get((speed, objective))
            ratio = (f", {old['wall_s'] / row['wall_s']:.2f}x faster, J "
                     f"{row['cost'] / old['cost'] - 1:+.2%}"
                     if old and row.get("cost") and old.get("cost") else "")
            print(f"v {speed:.3f} m/s  {objective:6s}  {row.get('status')}  wall "
                  f"{row['wall_s']:.1f} s (IPOPT {row.get('ipopt_s', 0):.1f} s, load "
                  f"{row['load_1min'][0]:.1f}-{row['load_1min'][1]:.1f})  J "
                  f"{row.get('cost')}  COT {row.get('cot_open_loop')}  clearance "
                  f"{row.get('min_clearance_m')} m"
                  + (f"  | before: wall {old['wall_s']:.1f} s (load "
                     f"{old['load_1min'][0]:.1f}-{old['load_1min'][1]:.1f}), J "
                     f"{old.get('cost')}, COT {old.get('cot_open_loop')}{ratio}"
                     if old else ""), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
