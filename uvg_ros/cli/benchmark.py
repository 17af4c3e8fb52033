"""``uvg-ros benchmark`` (Algorithm 1) and ``uvg-ros report`` (docs/RESULTS.md from it).

``benchmark`` writes into ``--out DIR``: results.json (every point's row, failures
included, without the heavy parts), results.csv (the same rows flattened),
traces.json (one gait cycle per point, for Figs. 6-7), trajectories/ (each solved TOPT
step as a trajectory file) and figures/ (Figs. 6-10 and the cost per update);
points/ keeps each finished point for ``--resume``.
"""

from __future__ import annotations

import json
import math
import sys
from contextlib import ExitStack
from pathlib import Path

from uvg_ros import progress
from uvg_ros.benchmark.settings import BenchmarkSettings
from uvg_ros.benchmark.sweep import lean, run_benchmark, trace_key
from uvg_ros.cli import stopping
from uvg_ros.cli.topt import parse_passes
from uvg_ros.errors import UvgError
from uvg_ros.io.jsonsafe import plain
from uvg_ros.model import params as params_mod
from uvg_ros.model.cache import write_json_atomic
from uvg_ros.model.equations import BipedModel
from uvg_ros.optim.trajectory_file import FORMAT
from uvg_ros.parallel import evaluation_client
from uvg_ros.ros.output_paths import check_directory, check_file

DEFAULTS = BenchmarkSettings()
#: Exit code of a benchmark stopped by a signal (as ``cli.main``'s).
EXIT_STOPPED = 130


def add_arguments(parser):
    parser.add_argument("--params", required=True, metavar="FILE",
                        help="biped parameter file (YAML) of the active biped")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="output directory (created; results.json, figures/, ...)")
    parser.add_argument("--a-star-step", type=float, default=DEFAULTS.a_star_step_deg,
                        metavar="DEG", help="a* grid over the stable passive range (deg, "
                        f"default {DEFAULTS.a_star_step_deg:g})")
    parser.add_argument("--scan-from", type=float, default=DEFAULTS.scan_from_deg,
                        metavar="DEG", help="window the passive scan searches for the "
                        f"stable range (deg, default {DEFAULTS.scan_from_deg:g})")
    parser.add_argument("--scan-to", type=float, default=DEFAULTS.scan_to_deg,
                        metavar="DEG", help=f"(default {DEFAULTS.scan_to_deg:g})")
    parser.add_argument("--speeds", type=int, default=DEFAULTS.speeds, metavar="N",
                        help="evenly spaced TOPT+NMPC speeds besides the UVG speeds "
                        f"(default {DEFAULTS.speeds})")
    parser.add_argument("--speed-margin", type=float, default=DEFAULTS.speed_margin,
                        metavar="F", help="speeds over [min V*/F, max V* x F] (default "
                        f"{DEFAULTS.speed_margin:g}, Algorithm 1 line 8)")
    parser.add_argument("--steps", type=int, default=DEFAULTS.steps, metavar="N",
                        help=f"steps measured per walk (default {DEFAULTS.steps})")
    parser.add_argument("--settle-steps", type=int, default=DEFAULTS.settle_steps,
                        metavar="N", help="steps discarded before them (default "
                        f"{DEFAULTS.settle_steps})")
    parser.add_argument("--passes", default=",".join(map(str, DEFAULTS.topt_passes)),
                        metavar="N1,N2", help="TOPT collocation intervals per pass")
    parser.add_argument("--topt-max-iter", type=int, default=DEFAULTS.topt_max_iter,
                        metavar="K", help="IPOPT iterations per TOPT pass attempt "
                        f"(default {DEFAULTS.topt_max_iter})")
    parser.add_argument("--no-schedule-search", action="store_true",
                        help="TOPT keeps each start's rigid-cap schedule (no local search "
                             "on it after each pass: up to ~10x faster, J up to 36 %% higher)")
    parser.add_argument("--objectives", default=",".join(DEFAULTS.objectives),
                        metavar="A,B", help="TOPT families, each over the whole speed grid "
                        "(effort: the integral of squared torques, eq. 16; cot: eq. 25's "
                        f"motor work; default {','.join(DEFAULTS.objectives)})")
    parser.add_argument("--clearance", type=float, default=DEFAULTS.clearance_m,
                        metavar="M", help="peak of TOPT's swing-foot clearance floor (m, "
                        f"default {DEFAULTS.clearance_m:g}: below the clearance UVG's "
                        "gait keeps at every a* of the default sweep)")
    parser.add_argument("--nmpc-economic", type=float, default=DEFAULTS.nmpc_economic_weight,
                        metavar="W", help="weight of the absolute motor work in the NMPC's "
                        "stage cost (1/J; 0: tracking only; default "
                        f"{DEFAULTS.nmpc_economic_weight:g})")
    parser.add_argument("--nmpc-torque-weight", type=float,
                        default=DEFAULTS.nmpc_torque_weight, metavar="R",
                        help="the NMPC's weight on the deviation from the plan's torque "
                        f"(1/(N m)^2, default {DEFAULTS.nmpc_torque_weight:g})")
    parser.add_argument("--no-nmpc-compare", action="store_true",
                        help="walk each plan with the chosen NMPC only (by default the "
                             "other variant walks it too, recorded as nmpc_other)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="K",
                       help="local Dask workers (default: one per core; 1: serial)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="an existing Dask cluster's scheduler (e.g. tcp://host:8786)")
    parser.add_argument("--resume", action="store_true",
                        help="reuse the points an earlier run of the same design and "
                             "settings left in DIR/points")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    parser.add_argument("--json", action="store_true",
                        help="print results.json's content on stdout")


def run(args) -> int:
    settings = BenchmarkSettings(
        a_star_step_deg=args.a_star_step, scan_from_deg=args.scan_from,
        scan_to_deg=args.scan_to, speeds=args.speeds, speed_margin=args.speed_margin,
        steps=args.steps,
        settle_steps=args.settle_steps, topt_passes=parse_passes(args.passes),
        topt_max_iter=args.topt_max_iter,
        topt_schedule_search=not args.no_schedule_search,
        objectives=tuple(o.strip() for o in args.objectives.split(",") if o.strip()),
        clearance_m=args.clearance, nmpc_economic_weight=args.nmpc_economic,
        nmpc_torque_weight=args.nmpc_torque_weight,
        nmpc_compare=not args.no_nmpc_compare).check()
    out = Path(args.out)
    check_directory(out, "--out")  # before the sweep, not at its first write
    model = BipedModel(params_mod.load(args.params))
    def log(line: str):
        if not progress.quiet():
            print(line, file=sys.stderr, flush=True)

    def partial(results: dict):
        # results.json as far as the sweep got: readable (and reportable, marked
        # partial) if the run stops before the end
        results["params"] = str(args.params)
        write_results(results, out)

    try:
        with ExitStack() as cluster:
            client = cluster.enter_context(evaluation_client(args.workers, args.scheduler))
            results = run_benchmark(model, settings, out, client, args.resume, log, partial)
    except stopping.Stopped as stop:
        print(f"uvg-ros benchmark: {stop}; {_kept(out)}", file=sys.stderr)
        return EXIT_STOPPED
    results["params"] = str(args.params)
    written = write_results(results, out)
    if not args.no_figures:
        from uvg_ros.report.benchmark_figures import write_figures

        written["figures"] = [str(p) for p in write_figures(results, _traces(results), out)]
    if args.json:
        print(json.dumps(plain(_lean_results(results)), allow_nan=False))
    else:
        _print_summary(results, written)
    return 0


def _kept(out: Path) -> str:
    """What a stopped benchmark leaves in ``out``: the points it finished (a stop is not
    a result: the point file of a TOPT solve the stop ended is removed, so ``--resume``
    solves it again) and its partial results.json."""
    finished = 0
    for path in sorted((out / "points").glob("*.json")):
        try:
            row = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if str(row.get("detail", "")).startswith("stopped by SIG"):
            path.unlink()
        else:
            finished += 1
    results = out / "results.json"
    return (f"{finished} finished points kept in {out / 'points'} (--resume goes on from "
            "them)" + (f", partial results in {results}" if results.is_file() else ""))


def _lean_results(results: dict) -> dict:
    return {**results, "uvg": [lean(r) for r in results["uvg"]],
            "topt_nmpc": [lean(r) for r in results["topt_nmpc"]]}


def _traces(results: dict) -> dict:
    return {"uvg": {f"{r['a_star_deg']:g}": r["trace"] for r in results["uvg"]
                    if "trace" in r},
            "topt_nmpc": {trace_key(r): r["trace"] for r in results["topt_nmpc"]
                          if "trace" in r}}


def write_results(results: dict, out: Path) -> dict:
    """results.json, results.csv, traces.json and trajectories/ under ``out``."""
    paths = {"results": out / "results.json", "csv": out / "results.csv",
             "traces": out / "traces.json"}
    write_json_atomic(paths["results"], plain(_lean_results(results)))
    write_json_atomic(paths["traces"], plain(_traces(results)))
    paths["csv"].write_text(csv_text(results))
    trajectories = out / "trajectories"
    trajectories.mkdir(exist_ok=True)
    for row in results["topt_nmpc"]:
        sol = row.get("solution")
        if sol is not None and sol.get("format") == FORMAT:
            write_json_atomic(trajectories / f"topt_{row.get('objective', 'effort')}_"
                              f"v{row['speed_mps']:.4f}.json", sol)
    return {k: str(v) for k, v in paths.items()}


#: CSV columns: (header, row key path) for both methods' rows.
CSV_COLUMNS = [
    ("method", None), ("objective", ("objective",)), ("status", ("status",)),
    ("a_star_deg", ("a_star_deg",)),
    ("speed_mps", ("speed_mps",)), ("speed_nmpc_mps", ("speed_nmpc_mps",)),
    ("step_period_s", ("step_period_s",)), ("cot", ("cot",)), ("cot_net", ("cot_net",)),
    ("cot_theory", ("cot_theory",)), ("cot_topt", ("cot_topt",)),
    ("cot_net_topt", ("cot_net_topt",)), ("cot_uvg_step", ("cot_uvg_step",)),
    ("cot_nmpc", ("cot_nmpc",)), ("cot_net_nmpc", ("cot_net_nmpc",)),
    ("min_clearance_m", ("min_clearance_m",)),
    ("min_clearance_topt_m", ("min_clearance_topt_m",)),
    ("cost", ("cost",)), ("cost_uvg", ("cost_uvg",)), ("solve_s", ("solve_s",)),
    ("update_us", ("update_us",)), ("update_ms", ("update_ms",)),
    ("fallbacks", ("fallbacks",)),
    *[(f"torso_deg_{s}", ("torso_deg", s)) for s in ("mean", "min", "max")],
    *[(f"torque_{m}_{s}_Nm", ("torque_Nm", m, s))
      for m in ("leg1_hip", "leg1_knee", "leg2_hip", "leg2_knee")
      for s in ("mean", "min", "max")],
    ("detail", ("detail",)),
]


def csv_text(results: dict) -> str:
    import csv
    import io

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow([name for name, _ in CSV_COLUMNS])
    for method in ("uvg", "topt_nmpc"):
        for row in results[method]:
            cells = []
            for _, path in CSV_COLUMNS:
                if path is None:
                    cells.append(method)
                    continue
                value = row
                for key in path:
                    value = value.get(key) if isinstance(value, dict) else None
                if isinstance(value, float) and not math.isfinite(value):
                    value = None
                cells.append("" if value is None else value)
            writer.writerow(cells)
    return buffer.getvalue()


def _print_summary(results: dict, written: dict):
    uvg = [r for r in results["uvg"] if r["status"] == "ok"]
    nmpc = [r for r in results["topt_nmpc"] if r["status"] == "ok"]
    lo, hi = results["scan"]["stable_range_deg"]
    print(f"stable passive range     {lo:.3f} .. {hi:.3f} deg")
    print(f"UVG                      {len(uvg)} of {len(results['uvg'])} a* walked"
          + (f", {min(r['speed_mps'] for r in uvg):.3f} .. "
             f"{max(r['speed_mps'] for r in uvg):.3f} m/s" if uvg else ""))
    for objective in dict.fromkeys(r.get("objective", "effort")
                                   for r in results["topt_nmpc"]):
        rows = [r for r in results["topt_nmpc"] if r.get("objective", "effort") == objective]
        walked = [r for r in nmpc if r in rows]
        print(f"{f'TOPT({objective})+NMPC':<25}{len(walked)} of {len(rows)} speeds tracked")
    print(f"wall time                {results['wall_time_s']:.0f} s")
    for key, path in written.items():
        if key != "figures":
            print(f"{key:<25}{path}")
    for path in written.get("figures", []):
        print(f"{'figure':<25}{path}")


# ------------------------------------------------------------------------ report
def add_report_arguments(parser):
    parser.add_argument("results", metavar="DIR",
                        help="a benchmark's output directory (with results.json)")
    parser.add_argument("-o", "--output", metavar="PATH",
                        help="the report (Markdown; default DIR/RESULTS.md, beside its "
                             "input); its figures go to a figures/ folder beside it")


def run_report(args) -> int:
    from uvg_ros.report.results_md import write_report

    source = Path(args.results)
    output = Path(args.output) if args.output else source / "RESULTS.md"
    check_file(output, "-o" if args.output else "")
    try:
        results = json.loads((source / "results.json").read_text())
        traces = json.loads((source / "traces.json").read_text())
    except FileNotFoundError as err:
        raise UvgError(f"{args.results}: not a benchmark output ({err.filename} is "
                       "missing)") from None
    except ValueError as err:
        raise UvgError(f"{args.results}: results.json is not JSON ({err})") from None
    path = write_report(results, traces, output)
    print(f"written {path}", file=sys.stderr)
    return 0
