"""``uvg-ros``: the command line. One function per subcommand, registered in COMMANDS.

Exit codes: 0 success; 1 no gait found (``--json`` mode, which prints
``{"found": false, ...}``); 2 bad input or any other ``UvgError`` (one line
``uvg-ros: error: <message>`` on stderr, never a traceback) and argparse usage errors;
3 ``analyze`` of a recording that lacks a topic (its figures "unavailable", one warning
line per topic; ``--allow-partial`` gives 0); 141 (128 + SIGPIPE) when stdout is closed
early (``uvg-ros ... | head``): silent, the status a shell shows for any command a
closed pipe stopped, so ``set -o pipefail`` scripts see what ``cat`` would give them,
and not 0, since the output was not all delivered.
Slopes on the command line are in degrees, negative downhill.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uvg_ros import progress
from uvg_ros.cli import benchmark as benchmark_cli
from uvg_ros.cli import topt as topt_cli
from uvg_ros.cli import walk as walk_cli
from uvg_ros.cli.arguments import add_params
from uvg_ros.errors import UvgError
from uvg_ros.gait.passive import EDGE_RESOLUTION_DEG, find_passive_gait, passive_model, scan
from uvg_ros.gait.poincare import GaitNotFound
from uvg_ros.io.jsonsafe import plain
from uvg_ros.model import params as params_mod
from uvg_ros.parallel import evaluation_client
from uvg_ros.ros import analyze, bag, launcher


@dataclass(frozen=True)
class Command:
    """A subcommand: ``add_arguments(parser)`` declares it, ``run(args) -> exit code``."""

    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


# ----------------------------------------------------------------------------- passive
def _passive_arguments(parser):
    add_params(parser, "biped parameter file (YAML); a torso is carried at the hip")
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--slope", type=float, metavar="DEG",
                      help="find the passive gait on this slope (deg, negative downhill)")
    what.add_argument("--scan", action="store_true",
                      help="continue the gait over a range of slopes, report the stable range")
    parser.add_argument("--from", dest="slope_from", type=float, metavar="DEG",
                        help="--scan: first slope (deg, default -0.2)")
    parser.add_argument("--to", dest="slope_to", type=float, metavar="DEG",
                        help="--scan: last slope (deg, default -2.0)")
    parser.add_argument("--step", dest="slope_step", type=float, metavar="DEG",
                        help="--scan: slope increment (deg, default 0.1)")
    parser.add_argument("--guess", metavar="JSON_FILE",
                        help="initial section state: a JSON list, or an object with "
                             "'state' (e.g. the output of --json)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _read_guess(path, model):
    """(state (2 n_angles,), slope_deg or None) from a --guess file."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise UvgError(f"{path}: no such guess file") from None
    except (OSError, ValueError) as err:
        raise UvgError(f"{path}: not a JSON guess ({err})") from None
    slope_deg = None
    if isinstance(data, dict):
        slope_deg = data.get("slope_deg")
        data = data.get("state")
    size = 2 * model.n_angles
    ok = (isinstance(data, list) and len(data) == size
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in data))
    if not ok:
        raise UvgError(f"{path}: the guess must be a list of {size} numbers (section "
                       "state: angles then rates), or an object whose 'state' is one")
    if not isinstance(slope_deg, (int, float)) or isinstance(slope_deg, bool):
        slope_deg = None
    return np.array(data, dtype=float), slope_deg


def _scan_slopes_deg(args):
    lo = -0.2 if args.slope_from is None else args.slope_from
    hi = -2.0 if args.slope_to is None else args.slope_to
    step = 0.1 if args.slope_step is None else abs(args.slope_step)
    if step <= 0 or not all(math.isfinite(v) for v in (lo, hi, step)):
        raise UvgError("--from, --to and --step must be finite, and --step non-zero")
    count = int(math.floor(abs(hi - lo) / step + 1e-9)) + 1
    if count > 1000:
        raise UvgError(f"--scan would try {count} slopes; use a larger --step")
    direction = 1.0 if hi >= lo else -1.0
    return [lo + direction * i * step for i in range(count)]


def _passive(args) -> int:
    if not args.scan and any(v is not None for v in
                             (args.slope_from, args.slope_to, args.slope_step)):
        raise UvgError("--from, --to and --step go with --scan, not --slope")
    if args.slope is not None and not math.isfinite(args.slope):
        raise UvgError(f"--slope must be finite (got {args.slope})")
    params = params_mod.load(args.params)
    model = passive_model(params)
    guess, guess_slope = _read_guess(args.guess, model) if args.guess else (None, None)
    about = {"params": str(args.params), "design": params.name,
             "torso_at_hip": params.torso is not None}

    if not args.scan:
        try:
            gait = find_passive_gait(model, math.radians(args.slope), guess)
        except GaitNotFound as err:
            if not args.json:
                raise
            _print_json({"found": False, "slope_deg": args.slope, "reason": str(err),
                         **about})
            return 1
        summary = gait.summary()
        if args.json:
            _print_json({**summary, **about})
        else:
            _print_gait(summary, about)
        return 0

    slopes_deg = _scan_slopes_deg(args)
    start = math.radians(guess_slope) if guess_slope is not None else None
    result = scan(model, [math.radians(s) for s in slopes_deg], guess, start)
    rows = [p.summary() for p in result.points]
    window = result.stable_range()
    stable = None if window is None else sorted(math.degrees(s) for s in window)
    edges = [e.summary() for e in result.edges]
    if not result.found:
        reasons = [r["reason"] for r in rows if r.get("reason")]
        reason = "no passive gait found on any slope tried" + (
            f" ({reasons[0]})" if reasons else "")
        if not args.json:
            raise GaitNotFound(reason)
        _print_json({"found": False, "reason": reason, "stable_range_deg": None,
                     "edges": [], "gaits": rows, **about})
        return 1
    if args.json:
        _print_json({"found": True, "stable_range_deg": stable, "edges": edges,
                     "resolution_deg": EDGE_RESOLUTION_DEG,
                     "start_slope_deg": math.degrees(result.start), "gaits": rows,
                     "branch": [p.summary() for p in result.branch], **about})
    else:
        _print_scan(rows, stable, edges, about)
    return 0


def _print_json(obj):
    print(json.dumps(plain(obj), allow_nan=False))


def _describe(about):
    torso = " (passive reference: torso mass at the hip)" if about["torso_at_hip"] else ""
    return f"{about['design']} from {about['params']}{torso}"


def _print_gait(s, about):
    eig = " ".join(f"{e:.3f}" for e in s["eigenvalues_abs"])
    print(f"passive gait of {_describe(about)} on {s['slope_deg']:.3f} deg")
    print(f"  step length   {s['step_length_m']:.4f} m")
    print(f"  step period   {s['step_period_s']:.4f} s")
    print(f"  speed         {s['speed_mps']:.4f} m/s")
    print(f"  |eigenvalues| {eig}")
    print(f"  stable        {'yes' if s['stable'] else 'no'}")
    print(f"  (Newton: {s['newton_iterations']} iterations, "
          f"residual {s['fixed_point_residual']:.1e})")


def _print_scan(rows, stable, edges, about):
    print(f"passive gaits of {_describe(about)}")
    print(f"  {'slope deg':>9}  {'length m':>8}  {'period s':>8}  {'speed m/s':>9}  "
          f"{'max|eig|':>8}  stable")
    for r in rows:
        if not r["found"]:
            print(f"  {r['slope_deg']:9.3f}  no gait: {r['reason']}")
            continue
        print(f"  {r['slope_deg']:9.3f}  {r['step_length_m']:8.4f}  {r['step_period_s']:8.4f}  "
              f"{r['speed_mps']:9.4f}  {r['eigenvalues_abs'][0]:8.3f}  "
              f"{'yes' if r['stable'] else 'no'}")
    if stable is None:
        print("stable range: none (no stable gait on the slopes tried)")
    else:
        print(f"stable range: {stable[0]:.3f} .. {stable[1]:.3f} deg "
              f"(ends located to {EDGE_RESOLUTION_DEG:g} deg)")
        for e in edges:
            print(f"  {e['side']} end {e['stable_slope_deg']:.3f} deg: {e['detail']}")


# ------------------------------------------------------------------------------ design
def _design_arguments(parser):
    add_params(parser, "the start design (parameter file)", metavar="START.yaml")
    parser.add_argument("--space", required=True, metavar="SPACE.yaml",
                        help="named parameters with bounds, goals, evaluation and search "
                             "settings (see config/design_space.yaml)")
    parser.add_argument("-o", "--output", required=True, metavar="NEW.yaml",
                        help="where the best design goes (written as the search goes)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="K",
                       help="Dask LocalCluster worker processes on 127.0.0.1 (default 2; "
                            "1: in this process, no Dask)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="an existing Dask scheduler (e.g. tcp://host:8786)")
    parser.add_argument("--resume", action="store_true",
                        help="reuse the candidates evaluated before (NEW.evals.jsonl)")
    parser.add_argument("--time-limit", dest="time_limit", type=float, metavar="MIN",
                        help="stop evaluating new candidates after MIN minutes")
    parser.add_argument("--maxiter", type=int, metavar="N", help="override search.maxiter")
    parser.add_argument("--popsize", type=int, metavar="N", help="override search.popsize")
    parser.add_argument("--no-verify", dest="verify", action="store_false",
                        help="skip re-verifying the best design from scratch")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _design(args) -> int:
    from dataclasses import replace

    from uvg_ros.gait import design_search as ds

    if args.workers is not None and args.workers < 1:
        raise UvgError(f"--workers must be >= 1 (got {args.workers})")
    for name, least in (("maxiter", 0), ("popsize", 1)):
        value = getattr(args, name)
        if value is not None and value < least:
            raise UvgError(f"--{name} must be >= {least} (got {value})")
    if args.time_limit is not None and not (math.isfinite(args.time_limit)
                                            and args.time_limit > 0):
        raise UvgError(f"--time-limit must be a positive number of minutes "
                       f"(got {args.time_limit})")
    start = params_mod.load(args.params)
    space = ds.load_space(args.space, start)
    settings = replace(space.search, **{k: getattr(args, k) for k in ("maxiter", "popsize")
                                        if getattr(args, k) is not None})
    space = replace(space, search=settings)
    output = Path(args.output)
    if output.resolve() == Path(args.params).resolve():
        raise UvgError("-o must not be the start design's file")
    limit = None if args.time_limit is None else 60.0 * args.time_limit
    workers = 2 if args.workers is None and not args.scheduler else args.workers
    if workers == 1:
        result = ds.search(args.params, space, output, resume=args.resume,
                           time_limit_s=limit)
    else:
        with evaluation_client(workers, args.scheduler) as client:
            result = ds.search(args.params, space, output, ds.DaskMap(client),
                               resume=args.resume, time_limit_s=limit)
    if result.best_x is None:
        raise UvgError("the design search evaluated no candidate")
    best = ds.apply(start, space.names, result.best_x)
    out = {"output": str(output), "evaluations": result.evaluations,
           "replayed_from_cache": result.replayed, "wall_s": result.wall_s,
           "stopped_by_time_limit": result.stopped, "best_parameters": result.named,
           "best_score": result.best_score, "best_search_result": result.best_result}
    if args.verify:
        verified = ds.verify(best, space.goals, space.evaluation)
        out["verified"] = verified
        header = ds._header(args.params, space, {"score": result.best_score,
                                                 "x": result.best_x,
                                                 "result": result.best_result}, "final")
        window = verified.get("range_deg")
        header += ("\nRe-verified from scratch (no seeds, scan ends to 0.01 deg): stable "
                   + (f"{window[0]:.3f} .. {window[1]:.3f} deg" if window else "none")
                   + f", speed {verified.get('speed_mps', math.nan):.4f} m/s, period "
                   f"{verified.get('step_period_s', math.nan):.4f} s, closed-loop max|eig| "
                   f"{verified.get('closed_loop_eig_max', math.nan):.4f}, goals "
                   f"{'met' if verified['goals_met'] else 'not all met'}")
        ds.write_design(output, best, header)
    if args.json:
        _print_json(out)
        return 0
    print(f"design search: {result.evaluations} candidates evaluated "
          f"({result.replayed} from the cache) in {result.wall_s:.0f} s"
          + (" (stopped by the time limit)" if result.stopped else ""))
    print("  best: " + ", ".join(f"{k} = {v:.5g}" for k, v in result.named.items()))
    print(f"  score {result.best_score:.4f}; written to {output}")
    if args.verify:
        v = out["verified"]
        window = v.get("range_deg")
        print("  re-verified: stable range "
              + (f"{window[0]:.3f} .. {window[1]:.3f} deg" if window else "none")
              + f", speed {v.get('speed_mps', math.nan):.4f} m/s, period "
              f"{v.get('step_period_s', math.nan):.4f} s, closed-loop max|eig| "
              f"{v.get('closed_loop_eig_max', math.nan):.4f}; goals "
              + ("met" if v["goals_met"] else "missed: " + ", ".join(
                  k for k, m in v["goal_misses"].items() if m > 0)))
    return 0


# ------------------------------------------------------------------------------ table
COMMANDS: dict[str, Command] = {
    "passive": Command("passive gaits: fixed point, stability, slope scan",
                       _passive_arguments, _passive),
    "torso": Command("torso design for UVG: u_c over the cycle, equilibria, margin",
                     walk_cli.torso_arguments, walk_cli.torso),
    "walk": Command("walk the active biped on level ground (library simulator)",
                    walk_cli.walk_arguments, walk_cli.walk_command),
    "run": Command("run the ROS 2 stack (simulator, controller, COT monitor, recorder)",
                   launcher.add_arguments, launcher.run),
    "analyze": Command("analyse a recorded run (MCAP) offline: speed, COT, torques, plots "
                       f"(exit {analyze.PARTIAL} if a topic is missing)",
                       analyze.add_arguments, analyze.run),
    "bag": Command("recordings: recover the MCAP file of a killed recorder (every complete "
                   "chunk)", bag.add_arguments, bag.run),
    "design": Command("design search: maximise the stable passive range under goals "
                      "(differential evolution on Dask)", _design_arguments, _design),
    "topt": Command("trajectory optimisation of one periodic step at a given speed (TOPT)",
                    topt_cli.add_arguments, topt_cli.run),
    "benchmark": Command("Algorithm 1: UVG against TOPT+NMPC across speeds (results, CSV, "
                         "figures; parallel on Dask, resumable)",
                         benchmark_cli.add_arguments, benchmark_cli.run),
    "report": Command("write docs/RESULTS.md (the paper's numbers next to ours) from a "
                      "benchmark's results", benchmark_cli.add_report_arguments,
                      benchmark_cli.run_report),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uvg-ros",
        description="UVG control of a planar kneed biped: tools on the library core.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, command in COMMANDS.items():
        p = sub.add_parser(name, help=command.help, description=command.help)
        command.add_arguments(p)
        p.add_argument("--quiet", action="store_true",
                       help="no progress lines on stderr (errors and warnings still)")
        p.set_defaults(_run=command.run)
    return parser


def main(argv=None) -> int:
    """Console-script entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    if args.quiet:
        progress.configure(quiet=True)
        os.environ["UVG_ROS_QUIET"] = "1"  # and the nodes `run` starts
    try:
        code = args._run(args)
        sys.stdout.flush()  # here, not at exit, so that a closed pipe is caught below
        return code
    except UvgError as err:
        print(f"uvg-ros: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader went away (``| head``). Python flushes stdout again at exit: point it
        # at /dev/null so that flush cannot fail a second time.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return 128 + signal.SIGPIPE


if __name__ == "__main__":
    sys.exit(main())
