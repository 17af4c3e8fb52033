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

Each run also prints where its time went (``profile``): IPOPT's attempts by kind (the
passes from each start, the cap schedule's moves, paying or not), their iterations,
CasADi's function evaluation (``t_wall_nlp_*``) against the rest of IPOPT (the linear
solves and IPOPT's own work), the one-off construction of each problem the process
builds (its first solve's time above its iterations at the process's mean rate) and
the time outside IPOPT. The command runs in a child process of this script that wraps
``optim.solve``'s attempt to read IPOPT's statistics after it (the solver itself runs
unchanged).

``--sweep-estimate`` adds, per objective, a continuation (``--guess`` the speed's own
solution at the next speed up, ``--no-uvg-check``: the sweep's neighbour start, one
fine pass and its search) and prints an estimate, not a run, of the default
``uvg-ros benchmark`` on ``--workers`` Dask workers (``sweep_estimate``).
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


def one_speed(params: str, speed: float, objective: str, clearance: float,
              output: Path, extra: tuple[str, ...] = ()) -> dict:
    """`uvg-ros topt --speed V --objective O --clearance M --json -o OUTPUT`, timed,
    with its profile (``profiled``)."""
    profile_file = output.with_suffix(".profile.json")
    cmd = [sys.executable, __file__, "--child", str(profile_file), "topt", "--params",
           params, "--speed", str(speed), "--objective", objective, "--clearance",
           str(clearance), "-o", str(output), "--json", "--no-check", *extra]
    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    row = {"speed": speed, "objective": objective, "clearance_m": clearance,
           "wall_s": wall, "load_1min": [load_before, os.getloadavg()[0]],
           "exit": done.returncode}
    if extra:
        row["options"] = list(extra)
    if profile_file.exists():
        row["profile"] = summary(json.loads(profile_file.read_text()), wall)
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


def profiled(profile_file: str, argv: list[str]) -> int:
    """Run ``uvg-ros ARGV`` in this process, each IPOPT attempt of ``optim.solve``
    wrapped to record its N, barrier update, budget, iterations, time, whether the
    process built its problem for it, and CasADi's ``t_wall_nlp_*``; the records go to
    ``profile_file`` as JSON when the command ends."""
    import uvg_ros.optim.solve as solve
    from uvg_ros.cli.main import main as cli_main

    attempts: list[dict] = []
    last: dict = {}
    problem_for, solve_once = solve.problem_for, solve._solve_once

    def built(model, settings, N, locks=None, verbose=False, mu=solve.MU_STRATEGY):
        new = solve._problem_key(model, settings, N, locks, mu) not in solve._PROBLEMS
        out = problem_for(model, settings, N, locks, verbose, mu)
        last.update(opti=out[0], new=new)
        return out

    def attempt(model, settings, N, guess, verbose, mu, budget=None):
        start = time.perf_counter()
        result = solve_once(model, settings, N, guess, verbose, mu, budget)
        record = result.passes[0]
        stats = last["opti"].stats()
        attempts.append({
            "N": N, "mu": mu, "budget": budget, "new_problem": last["new"],
            "wall_s": time.perf_counter() - start, "ipopt_s": record.solve_time_s,
            "iterations": record.iterations, "status": record.status,
            "cost": result.cost, "source": guess.source,
            "evaluation_s": sum(v for k, v in stats.items()
                                if k.startswith("t_wall_nlp_"))})
        return result

    solve.problem_for, solve._solve_once = built, attempt
    start = time.perf_counter()
    try:
        return cli_main(argv)
    finally:
        Path(profile_file).write_text(json.dumps(
            {"attempts": attempts, "command_s": time.perf_counter() - start}))


def summary(profile: dict, wall: float) -> dict:
    """Where one speed's ``wall`` seconds went, from ``profiled``'s records: IPOPT's
    attempts by kind (starts' passes, schedule moves that paid or not; a move pays when
    it ends below the cost before it), iterations, function evaluation against the
    rest of IPOPT, the one-off construction of each problem built (its first solve's
    time above its iterations at the mean rate of that N's other attempts) and the time
    outside IPOPT."""
    attempts = profile["attempts"]
    rate = {}
    for N in {a["N"] for a in attempts}:
        rest = [a for a in attempts if a["N"] == N and not a["new_problem"]]
        iterations = sum(a["iterations"] for a in rest)
        rate[N] = sum(a["ipopt_s"] for a in rest) / iterations if iterations else 0.0
    construction = sum(max(0.0, a["ipopt_s"] - a["iterations"] * rate[a["N"]])
                       for a in attempts if a["new_problem"])
    ipopt = sum(a["ipopt_s"] for a in attempts)
    evaluation = sum(a["evaluation_s"] for a in attempts)
    kinds: dict[str, dict] = {}
    incumbent = None  # the cost a move must beat: its pass's, lowered by each paying move
    for a in attempts:
        ok = a["status"] == "Solve_Succeeded"
        if a["budget"] is None:
            kind = f"pass N={a['N']} {a['mu']}"
            incumbent = a["cost"] if ok else None
        else:
            pays = ok and incumbent is not None and a["cost"] < incumbent * (1 - 1e-6)
            kind = f"move N={a['N']} {'paid' if pays else 'not taken'}"
            incumbent = a["cost"] if pays else incumbent
        entry = kinds.setdefault(kind, {"attempts": 0, "iterations": 0, "ipopt_s": 0.0})
        entry["attempts"] += 1
        entry["iterations"] += a["iterations"]
        entry["ipopt_s"] += a["ipopt_s"]
    return {"attempts": len(attempts), "iterations": sum(a["iterations"] for a in attempts),
            "ipopt_s": ipopt, "evaluation_s": evaluation,
            "construction_s": construction,
            "linear_solve_and_ipopt_s": ipopt - evaluation - construction,
            "outside_ipopt_s": wall - ipopt,
            "s_per_iteration": {str(N): r for N, r in sorted(rate.items())},
            "by_kind": kinds}


def print_profile(profile: dict) -> None:
    p = profile
    print(f"    {p['attempts']} IPOPT attempts, {p['iterations']} iterations, IPOPT "
          f"{p['ipopt_s']:.1f} s = function evaluation {p['evaluation_s']:.1f} s + linear "
          f"solves and IPOPT {p['linear_solve_and_ipopt_s']:.1f} s + construction "
          f"{p['construction_s']:.1f} s; outside IPOPT {p['outside_ipopt_s']:.1f} s; s per "
          "iteration " + ", ".join(f"N={N}: {r * 1e3:.0f} ms"
                                   for N, r in p["s_per_iteration"].items()))
    for kind, k in sorted(p["by_kind"].items(), key=lambda kv: -kv[1]["ipopt_s"]):
        print(f"      {kind:26s} {k['attempts']:3d} attempts {k['iterations']:5d} "
              f"iterations {k['ipopt_s']:7.1f} s")


#: The default sweep's speed grid (``benchmark.settings``; docs/perf/topt_speed_2026-12.md):
#: 31 speeds, 23 of them UVG's (the first wave: a full multi-start per family).
SWEEP_SPEEDS, SWEEP_UVG_SPEEDS = 31, 23
#: NMPC walks per point and family (the plan tracked, ``nmpc_compare``'s other
#: variant) and one walk's wall time (s; 5 + 10 steps, docs/perf/topt_speed_2026-12.md)
NMPC_WALKS, NMPC_WALK_S = 2, 20.0


def sweep_estimate(full_s: dict, continuation_s: dict, workers: int,
                   speeds: int = SWEEP_SPEEDS, uvg_speeds: int = SWEEP_UVG_SPEEDS,
                   walk_s: float = NMPC_WALK_S) -> dict:
    """Wall time (s) of the default sweep on ``workers`` workers, estimated from one
    speed's full multi-start (``full_s``, by objective) and one continuation
    (``continuation_s``): per family the UVG speeds' full solves, the other speeds'
    continuations and one polish wave (a continuation at every speed), each point's
    NMPC walks; perfect packing on the workers (a lower bound for the waves, whose
    makespan is set by their slowest point)."""
    work = {objective: uvg_speeds * full_s[objective]
            + (speeds - uvg_speeds) * continuation_s[objective]
            + speeds * continuation_s[objective] + speeds * NMPC_WALKS * walk_s
            for objective in full_s}
    total = sum(work.values())
    return {"worker_s": work, "total_worker_s": total, "workers": workers,
            "wall_s": total / workers}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        return profiled(argv[1], argv[2:])
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=str(REPO / "config" / "biped.yaml"))
    parser.add_argument("--speeds", default="0.3")
    parser.add_argument("--objectives", default="effort,cot")
    parser.add_argument("--clearance", type=float, default=DEFAULT_CLEARANCE_M)
    parser.add_argument("--reference", help="JSON lines of an earlier run to compare")
    parser.add_argument("--json", action="store_true", help="one JSON line per row")
    parser.add_argument("--sweep-estimate", action="store_true",
                        help="add a continuation per objective and estimate the sweep")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--continuation-step", type=float, default=0.01,
                        help="m/s above the speed for --sweep-estimate's continuation")
    args = parser.parse_args(argv)
    before = {}
    if args.reference:
        for line in Path(args.reference).read_text().splitlines():
            r = json.loads(line)
            before[(r["speed"], r["objective"]), tuple(r.get("options", ()))] = r
    print(f"{os.cpu_count()} cores; TOPT per speed (whole command, both passes, "
          "multi-start, schedule search)", file=sys.stderr)
    full: dict[str, float] = {}
    continued: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for speed in (float(v) for v in args.speeds.split(",")):
            for objective in args.objectives.split(","):
                solved = Path(tmp) / f"t_{speed}_{objective}.json"
                rows = [one_speed(args.params, speed, objective, args.clearance, solved)]
                full[objective] = rows[0]["wall_s"]
                if args.sweep_estimate and solved.exists():
                    rows.append(one_speed(
                        args.params, round(speed + args.continuation_step, 6), objective,
                        args.clearance, Path(tmp) / f"c_{speed}_{objective}.json",
                        ("--guess", str(solved), "--no-uvg-check")))
                    continued[objective] = rows[1]["wall_s"]
                for row in rows:
                    show(row, before.get(((row["speed"], objective),
                                          tuple(row.get("options", ())))), args.json)
    if args.sweep_estimate and continued.keys() == full.keys():
        est = sweep_estimate(full, continued, args.workers)
        line = (f"default sweep estimate (not a run): {est['total_worker_s']:.0f} "
                f"worker-s = {est['wall_s'] / 60:.1f} min on {est['workers']} workers ("
                + ", ".join(f"{o} {s:.0f} worker-s" for o, s in est["worker_s"].items())
                + f"; {SWEEP_SPEEDS} speeds, {SWEEP_UVG_SPEEDS} UVG speeds, "
                f"{NMPC_WALKS} NMPC walks of {NMPC_WALK_S:g} s per point; load "
                f"{os.getloadavg()[0]:.1f})")
        print(json.dumps({"sweep_estimate": est}) if args.json else line, flush=True)
    return 0


def show(row: dict, old: dict | None, as_json: bool) -> None:
    """One row as a JSON line or in words, with the reference run's figures."""
    if as_json:
        print(json.dumps(row), flush=True)
        return
    ratio = (f", {old['wall_s'] / row['wall_s']:.2f}x faster, J "
             f"{row['cost'] / old['cost'] - 1:+.2%}"
             if old and row.get("cost") and old.get("cost") else "")
    start = "continuation" if row.get("options") else "multi-start"
    print(f"v {row['speed']:.3f} m/s  {row['objective']:6s}  {start}  {row.get('status')}  "
          f"wall {row['wall_s']:.1f} s (IPOPT {row.get('ipopt_s', 0):.1f} s, load "
          f"{row['load_1min'][0]:.1f}-{row['load_1min'][1]:.1f})  J "
          f"{row.get('cost')}  COT {row.get('cot_open_loop')}  clearance "
          f"{row.get('min_clearance_m')} m"
          + (f"  | before: wall {old['wall_s']:.1f} s (load "
             f"{old['load_1min'][0]:.1f}-{old['load_1min'][1]:.1f}), J "
             f"{old.get('cost')}, COT {old.get('cot_open_loop')}{ratio}"
             if old else ""), flush=True)
    if "profile" in row:
        print_profile(row["profile"])


if __name__ == "__main__":
    sys.exit(main())
