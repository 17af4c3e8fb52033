"""``uvg-ros robustness``: every controller against every disturbance family, seeded
trials on Dask, resumable; rows per controller x speed x family x magnitude and the
largest magnitude survived in 95 % of the trials (``uvg_ros.robustness``)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from uvg_ros.cli.arguments import add_cluster, add_params
from uvg_ros.cli.walk import uvg_settings, uvg_settings_arguments
from uvg_ros.errors import UvgError
from uvg_ros.io.jsonsafe import plain
from uvg_ros.model import params as params_mod
from uvg_ros.parallel import evaluation_client
from uvg_ros.report.robustness_report import write_report
from uvg_ros.robustness import sweep
from uvg_ros.robustness.families import FAMILIES, family
from uvg_ros.robustness.trial import CONTROLLERS, Context, plan_for
from uvg_ros.ros import node_params
from uvg_ros.ros.output_paths import check_directory, check_file

#: The plan NMPC tracks when none is given: the committed TOPT(effort) step at 0.3 m/s,
#: looked for beside --params (config/ for config/biped.yaml); without it, UVG alone.
DEFAULT_PLAN = ("effort", 0.30, "topt_v0.30.json")
QUICK_TRIALS = 2
QUICK_SPEEDS = (0.30,)


def add_arguments(parser):
    add_params(parser)
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="where trials.jsonl and robustness.json go")
    add_cluster(parser)
    parser.add_argument("--resume", action="store_true",
                        help="keep the trials of DIR/trials.jsonl and run only the others")
    parser.add_argument("--quick", action="store_true",
                        help=f"a small grid: {QUICK_TRIALS} trials, 0.30 m/s, each family's "
                             "one or two magnitudes")
    parser.add_argument("--controllers", default=None, metavar="LIST",
                        help=f"comma-separated, of {', '.join(CONTROLLERS)} (default: uvg "
                             "and every NMPC with a plan)")
    parser.add_argument("--speeds", default=None, metavar="LIST",
                        help="m/s, comma-separated (default 0.28,0.30,0.40)")
    parser.add_argument("--families", default=",".join(FAMILIES), metavar="LIST",
                        help="comma-separated disturbance families")
    parser.add_argument("--trials", type=int, default=None, metavar="N",
                        help=f"seeded trials per random magnitude (default "
                             f"{sweep.DEFAULT_TRIALS})")
    parser.add_argument("--plan", action="append", default=None,
                        metavar="OBJECTIVE:SPEED:FILE",
                        help="a TOPT trajectory file NMPC(OBJECTIVE) tracks at SPEED m/s "
                             "(repeatable; default: effort:0.3:topt_v0.30.json beside "
                             "--params, if there)")
    parser.add_argument("--report", metavar="FILE.md", default=None,
                        help="where the report goes (default DIR/ROBUSTNESS.md; its "
                             "figures beside it in figures/); docs/ROBUSTNESS.md is an "
                             "explicit --report")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    uvg_settings_arguments(parser)


def _floats(text: str, name: str) -> tuple:
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UvgError(f"--{name}: expected comma-separated numbers (got {text!r})") from None
    if not values or min(values) <= 0:
        raise UvgError(f"--{name}: expected positive numbers (got {text!r})")
    return values


def _plans(args) -> tuple:
    if not args.plan:
        beside = Path(args.params).parent / DEFAULT_PLAN[2]
        return ((DEFAULT_PLAN[0], DEFAULT_PLAN[1], str(beside)),) if beside.is_file() else ()
    plans = []
    for text in args.plan:
        objective, _, rest = text.partition(":")
        speed, _, path = rest.partition(":")
        if objective not in ("effort", "cot") or not path:
            raise UvgError(f"--plan {text!r}: expected OBJECTIVE:SPEED:FILE with "
                           "OBJECTIVE effort or cot")
        try:
            found = node_params.resolve_data_file(path, Path(args.params).parent)
        except UvgError as err:
            raise UvgError(f"--plan {text!r}: {err}") from None
        plans.append((objective, _floats(speed, "plan")[0], str(found)))
    return tuple(plans)


def _grid(args, plans) -> sweep.Grid:
    trials = args.trials if args.trials is not None else (
        QUICK_TRIALS if args.quick else sweep.DEFAULT_TRIALS)
    if trials < 1:
        raise UvgError(f"--trials must be >= 1 (got {trials})")
    speeds = _floats(args.speeds, "speeds") if args.speeds else (
        QUICK_SPEEDS if args.quick else sweep.DEFAULT_SPEEDS)
    families = tuple(f for f in args.families.split(",") if f)
    for name in families:
        family(name)
    if args.controllers:
        controllers = tuple(c for c in args.controllers.split(",") if c)
        unknown = [c for c in controllers if c not in CONTROLLERS]
        if unknown:
            raise UvgError(f"--controllers: unknown {', '.join(unknown)} (of "
                           f"{', '.join(CONTROLLERS)})")
    else:
        planned = {f"nmpc_{objective}" for objective, _, _ in plans}
        controllers = tuple(c for c in CONTROLLERS if c == "uvg" or c in planned)
    skip = []
    for c in controllers:
        if c == "uvg":
            continue
        objective = c.removeprefix("nmpc_")
        missing = [v for v in speeds if plan_for(plans, objective, v) is None]
        if missing and args.controllers:
            raise UvgError(f"{c} needs a --plan {objective}:SPEED:FILE for "
                           f"{', '.join(f'{v:g}' for v in missing)} m/s")
        if missing:
            print(f"uvg-ros: note: {c} has no plan at "
                  f"{', '.join(f'{v:g}' for v in missing)} m/s: left out there (--plan)",
                  file=sys.stderr)
            skip += [(c, v) for v in missing]
    return sweep.Grid(controllers, speeds, families, trials, args.quick, tuple(skip))


def run(args) -> int:
    out_dir = Path(args.out)
    check_directory(out_dir, "--out")
    report = Path(args.report) if args.report else out_dir / "ROBUSTNESS.md"
    check_file(report, "--report")
    if args.workers is not None and args.workers < 1:
        raise UvgError(f"--workers must be >= 1 (got {args.workers})")
    params = params_mod.load(args.params)  # a wrong file is the one line, before any note
    plans = _plans(args)
    grid = _grid(args, plans)
    uvg, _ = uvg_settings(args)
    context = Context(params, uvg, plans=plans)
    start = time.perf_counter()
    try:
        with evaluation_client(args.workers or 2, args.scheduler) as client:
            results = sweep.run(grid, context, out_dir, args.resume, client)
    except KeyboardInterrupt:
        print(f"uvg-ros: interrupted; the finished trials are in {out_dir / 'trials.jsonl'}"
              " (--resume continues)", file=sys.stderr)
        return 130
    table = sweep.rows(results)
    out = {"out": str(out_dir), "wall_s": time.perf_counter() - start,
           "grid": {"controllers": list(grid.controllers), "speeds": list(grid.speeds),
                    "families": list(grid.families), "trials": grid.trials,
                    "quick": grid.quick, "left_out": [list(p) for p in grid.skip]},
           "uvg_torso_damping": uvg.torso_damping, "plans": [list(p) for p in plans],
           "rows": table, "survived_95": sweep.bar_table(table)}
    (out_dir / "robustness.json").write_text(json.dumps(plain(out), indent=1))
    # the results are written before the figures: a plot that fails loses nothing
    written = write_report(plain(out), report, report.parent / "figures")
    out["report"] = [str(p) for p in written]
    if args.json:
        print(json.dumps(plain(out), allow_nan=False))
    else:
        _print(out)
    return 0


def _print(out):
    print(f"{'controller':<12} {'speed':>5}  {'family':<14} largest magnitude survived "
          "in 95 % of trials")
    for row in out["survived_95"]:
        best = "none" if row["survived_95"] is None else \
            f"{row['survived_95']:g} {row['unit']}"
        print(f"{row['controller']:<12} {row['speed']:>5.2f}  {row['family']:<14} {best} "
              f"(tried {', '.join(f'{m:g}' for m in row['tried'])})")
    print(f"{len(out['rows'])} rows in {out['out']}/robustness.json, "
          f"{out['wall_s']:.0f} s")
