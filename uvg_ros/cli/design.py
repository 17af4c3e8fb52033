"""``uvg-ros design``: the design search (differential evolution on Dask), the best
design written as it goes and re-verified from scratch."""

from __future__ import annotations

import json
import math
from pathlib import Path

from uvg_ros.cli.arguments import add_cluster, add_params
from uvg_ros.errors import UvgError
from uvg_ros.io.jsonsafe import plain
from uvg_ros.model import params as params_mod
from uvg_ros.parallel import evaluation_client


def add_arguments(parser):
    add_params(parser, "the start design (parameter file)", metavar="START.yaml")
    parser.add_argument("--space", required=True, metavar="SPACE.yaml",
                        help="named parameters with bounds, goals, evaluation and search "
                             "settings (see config/design_space.yaml)")
    parser.add_argument("-o", "--output", required=True, metavar="NEW.yaml",
                        help="where the best design goes (written as the search goes)")
    add_cluster(parser)
    parser.add_argument("--resume", action="store_true",
                        help="reuse the candidates evaluated before (NEW.evals.jsonl)")
    parser.add_argument("--time-limit", dest="time_limit", type=float, metavar="MIN",
                        help="stop evaluating new candidates after MIN minutes")
    parser.add_argument("--maxiter", type=int, metavar="N", help="override search.maxiter")
    parser.add_argument("--popsize", type=int, metavar="N", help="override search.popsize")
    parser.add_argument("--no-verify", dest="verify", action="store_false",
                        help="skip re-verifying the best design from scratch")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from uvg_ros.design.candidate import apply
    from uvg_ros.design.search import verify, write_design

    _check(args)
    start = params_mod.load(args.params)
    space = _space(args, start)
    output = Path(args.output)
    if output.resolve() == Path(args.params).resolve():
        raise UvgError("-o must not be the start design's file")
    result = _search(args, space, output)
    if result.best_x is None:
        raise UvgError("the design search evaluated no candidate")
    best = apply(start, space.names, result.best_x)
    out = {"output": str(output), "evaluations": result.evaluations,
           "replayed_from_cache": result.replayed, "wall_s": result.wall_s,
           "stopped_by_time_limit": result.stopped, "best_parameters": result.named,
           "best_score": result.best_score, "best_search_result": result.best_result}
    if args.verify:
        out["verified"] = verify(best, space.goals, space.evaluation)
        write_design(output, best, _final_header(args.params, space, result, out["verified"]))
    if args.json:
        print(json.dumps(plain(out), allow_nan=False))
    else:
        _print_summary(out, result, output)
    return 0


def _check(args):
    """The options' values (one error line for the first bad one)."""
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


def _space(args, start):
    """The space file with the search settings the options override."""
    from dataclasses import replace

    from uvg_ros.design.space import load_space

    space = load_space(args.space, start)
    settings = replace(space.search, **{k: getattr(args, k) for k in ("maxiter", "popsize")
                                        if getattr(args, k) is not None})
    return replace(space, search=settings)


def _search(args, space, output):
    """The search, in this process (``--workers 1``) or on Dask."""
    from uvg_ros.design.search import DaskMap, search

    limit = None if args.time_limit is None else 60.0 * args.time_limit
    workers = 2 if args.workers is None and not args.scheduler else args.workers
    if workers == 1:
        return search(args.params, space, output, resume=args.resume, time_limit_s=limit)
    with evaluation_client(workers, args.scheduler) as client:
        return search(args.params, space, output, DaskMap(client), resume=args.resume,
                      time_limit_s=limit)


def _final_header(start_path, space, result, verified) -> str:
    """The written design's comment: the search's result and its re-verification."""
    from uvg_ros.design.search import header

    comment = header(start_path, space, {"score": result.best_score, "x": result.best_x,
                                         "result": result.best_result}, "final")
    window = verified.get("range_deg")
    return comment + (
        "\nRe-verified from scratch (no seeds, scan ends to 0.01 deg): stable "
        + (f"{window[0]:.3f} .. {window[1]:.3f} deg" if window else "none")
        + f", speed {verified.get('speed_mps', math.nan):.4f} m/s, period "
        f"{verified.get('step_period_s', math.nan):.4f} s, closed-loop max|eig| "
        f"{verified.get('closed_loop_eig_max', math.nan):.4f}, goals "
        f"{'met' if verified['goals_met'] else 'not all met'}")


def _print_summary(out, result, output):
    print(f"design search: {result.evaluations} candidates evaluated "
          f"({result.replayed} from the cache) in {result.wall_s:.0f} s"
          + (" (stopped by the time limit)" if result.stopped else ""))
    print("  best: " + ", ".join(f"{k} = {v:.5g}" for k, v in result.named.items()))
    print(f"  score {result.best_score:.4f}; written to {output}")
    if "verified" in out:
        v = out["verified"]
        window = v.get("range_deg")
        print("  re-verified: stable range "
              + (f"{window[0]:.3f} .. {window[1]:.3f} deg" if window else "none")
              + f", speed {v.get('speed_mps', math.nan):.4f} m/s, period "
              f"{v.get('step_period_s', math.nan):.4f} s, closed-loop max|eig| "
              f"{v.get('closed_loop_eig_max', math.nan):.4f}; goals "
              + ("met" if v["goals_met"] else "missed: " + ", ".join(
                  k for k, m in v["goal_misses"].items() if m > 0)))
