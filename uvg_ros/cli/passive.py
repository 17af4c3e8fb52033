"""``uvg-ros passive``: the passive gait on one slope, or the scan over slopes (its
stable range, both ends located)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from uvg_ros.cli.arguments import add_params
from uvg_ros.errors import UvgError
from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.poincare import GaitNotFound, passive_step
from uvg_ros.gait.slope_scan import (
    EDGE_RESOLUTION_DEG,
    scan,
    slope_count,
    slope_grid_deg,
)
from uvg_ros.io.jsonsafe import plain
from uvg_ros.metrics.clearance import trajectory_clearance
from uvg_ros.model import params as params_mod


def add_arguments(parser):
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
    count = slope_count(lo, hi, step)
    if count > 1000:
        raise UvgError(f"--scan would try {count} slopes; use a larger --step")
    return slope_grid_deg(lo, hi, step)


def run(args) -> int:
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
        summary = {**gait.summary(), "min_clearance_m": _clearance(gait)}
        if args.json:
            _print_json({**summary, **about})
        else:
            _print_gait(summary, about)
        return 0

    slopes_deg = _scan_slopes_deg(args)
    start = math.radians(guess_slope) if guess_slope is not None else None
    result = scan(model, [math.radians(s) for s in slopes_deg], guess, start)
    rows = [{**p.summary(), **({"min_clearance_m": _clearance(p.gait)} if p.gait else {})}
            for p in result.points]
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


def _clearance(gait) -> float:
    """The swing foot's clearance (m, ``metrics.clearance``) over the gait's own step,
    measured from the slope's surface."""
    try:
        return trajectory_clearance(gait.model, passive_step(gait), 0, 1)
    except GaitNotFound:
        return math.nan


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
    print(f"  clearance     {s['min_clearance_m']:.5f} m (swing foot)")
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

