"""``uvg-ros basin``: how far UVG's cycle and its passive gait recover from a
perturbation of the Poincare section state, per direction (``gait.basin``)."""

from __future__ import annotations

import json
import math

from uvg_ros.cli.arguments import add_cluster, add_params
from uvg_ros.cli.walk import uvg_settings, uvg_settings_arguments
from uvg_ros.errors import UvgError
from uvg_ros.gait import basin
from uvg_ros.io.jsonsafe import plain
from uvg_ros.model import params as params_mod
from uvg_ros.parallel import evaluation_client


def add_arguments(parser):
    add_params(parser)
    parser.add_argument("--a-star", dest="a_star", type=float, default=-0.6, metavar="DEG",
                        help="virtual slope a* (deg, negative; default -0.6)")
    parser.add_argument("--systems", default=",".join(basin.SYSTEMS), metavar="LIST",
                        help="uvg (the closed loop on level ground), passive (its gait "
                             "on slope a*), comma-separated")
    parser.add_argument("--steps", type=int, default=basin.BasinSettings.steps,
                        help="steps a trial must survive (default %(default)s)")
    parser.add_argument("--bisections", type=int, default=basin.BasinSettings.bisections,
                        help="bisections per edge (default %(default)s)")
    add_cluster(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    uvg_settings_arguments(parser)


def run(args) -> int:
    if not (math.isfinite(args.a_star) and args.a_star < 0):
        raise UvgError(f"--a-star must be negative, a downhill slope (got {args.a_star:g})")
    if args.workers is not None and args.workers < 1:
        raise UvgError(f"--workers must be >= 1 (got {args.workers})")
    systems = tuple(s for s in args.systems.split(",") if s)
    settings = basin.BasinSettings(steps=args.steps, bisections=args.bisections).check()
    uvg, _ = uvg_settings(args)
    params = params_mod.load(args.params)
    with evaluation_client(args.workers or 2, args.scheduler) as client:
        edges = basin.basin(params, math.radians(args.a_star), systems, settings, uvg,
                            client)
    out = {"a_star_deg": args.a_star, "uvg_torso_damping": uvg.torso_damping,
           "settings": {"steps": settings.steps, "shrink": settings.shrink,
                        "bisections": settings.bisections},
           "edges": [e.to_dict() for e in edges]}
    if args.json:
        print(json.dumps(plain(out), allow_nan=False))
        return 0
    print(f"basin of attraction at a* = {args.a_star:g} deg (recovered: {settings.steps} "
          f"steps survived, ending within {settings.shrink:g} of the start's distance)")
    for e in edges:
        edge = f">= {e.radius:.4g}" if math.isinf(e.failed_at) else f"{e.radius:.4g}"
        print(f"  {e.system:<8} {e.coordinate:<12} {e.sign:+d}: {edge}"
              + (f"  ({e.failure})" if e.failure else ""))
    return 0
