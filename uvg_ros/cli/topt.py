"""``uvg-ros topt``: trajectory optimisation of one periodic step at a given speed.

Seeds the first pass with a UVG walk (``uvg_seed``, Algorithm 1 lines 9-13) or a
trajectory file, runs the passes, checks the result against the simulator and writes
the trajectory file only after a successful solve.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import asdict
from pathlib import Path

from uvg_ros.errors import UvgError
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.walk import report, uvg_setup, verified_passive_gait, walk
from uvg_ros.io.jsonsafe import plain
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.optim.guess import guess_from_trajectory
from uvg_ros.optim.solution import Guess, ToptError, ToptSettings, status_words
from uvg_ros.optim.solve import solve_topt
from uvg_ros.optim.trajectory_file import load, save
from uvg_ros.optim.verify import open_loop_check, periodicity_residual

#: Virtual slope (deg) of the UVG walk that seeds TOPT by default: the shallow end of
#: config/biped.yaml's passive range, its slowest UVG gait (0.41 m/s, docs/uvg_sweep.md),
#: the nearest UVG speed to the paper's v = 0.3 m/s (Algorithm 1, lines 9-13).
DEFAULT_GUESS_A_STAR_DEG = -0.40


def _uvg_walk(model: BipedModel, a_star: float, steps: int):
    """The UVG walk at ``a_star`` (rad) on level ground from the start of its passive
    gait: its walk report (COT after one settling step)."""
    setup = uvg_setup(model, verified_passive_gait(passive_model(model.params), a_star))
    traj = walk(model, setup.controller(), setup.initial, steps)
    return report(model, traj, a_star, setup.gait, settle_steps=1)


def uvg_seed(model: BipedModel, a_star: float, steps: int = 3) -> tuple[Guess, dict]:
    """A UVG walk at ``a_star`` (rad) for ``steps`` steps; its last step as a Guess and
    the walk's summary."""
    report = _uvg_walk(model, a_star, steps)
    if report.status != "ok":
        raise ToptError(f"the UVG walk at a* = {math.degrees(a_star):g} deg for the "
                        f"initial guess failed: {report.status} ({report.detail})")
    guess = guess_from_trajectory(model, report.trajectory)
    guess.source = f"UVG a*={math.degrees(a_star):g} deg, {report.speed_mps:.3f} m/s"
    return guess, report.summary()


def add_arguments(parser):
    """``uvg-ros topt``: options."""
    parser.add_argument("--params", required=True, metavar="FILE",
                        help="biped parameter file (YAML) of the active biped")
    parser.add_argument("--speed", type=float, required=True, metavar="V",
                        help="walking speed (m/s), eq. 20")
    parser.add_argument("-o", "--output", required=True, metavar="PATH",
                        help="trajectory file to write (JSON; written only on success)")
    guess = parser.add_mutually_exclusive_group()
    guess.add_argument("--guess", metavar="PATH",
                       help="seed the first pass with this trajectory file (e.g. TOPT at "
                            "a nearby speed)")
    guess.add_argument("--guess-a-star", type=float, metavar="DEG",
                       default=DEFAULT_GUESS_A_STAR_DEG,
                       help="else seed it with the UVG walk at this a* (deg, default "
                            f"{DEFAULT_GUESS_A_STAR_DEG:g})")
    parser.add_argument("--passes", default="15,40", metavar="N1,N2,..",
                        help="collocation intervals per pass (default 15,40)")
    parser.add_argument("--max-iter", type=int, default=ToptSettings.max_iter, metavar="K",
                        help=f"IPOPT iterations per pass (default {ToptSettings.max_iter})")
    parser.add_argument("--no-check", action="store_true",
                        help="skip the open-loop re-simulation of the result")
    parser.add_argument("--verbose", action="store_true", help="print IPOPT's iterations")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _passes(text: str) -> tuple:
    try:
        passes = tuple(int(p) for p in text.split(","))
    except ValueError:
        raise UvgError(f"--passes must be integers separated by commas (got {text!r})") \
            from None
    if not passes or min(passes) < 2:
        raise UvgError(f"--passes: every pass needs N >= 2 intervals (got {text!r})")
    return passes


def run(args) -> int:
    """``uvg-ros topt``: 0 solved and written, 1 the solve failed (nothing written),
    2 bad input."""
    if not (math.isfinite(args.speed) and args.speed > 0):
        raise UvgError(f"--speed must be a positive number of m/s (got {args.speed})")
    if not (math.isfinite(args.guess_a_star) and args.guess_a_star < 0):
        raise UvgError(f"--guess-a-star must be negative, a downhill virtual slope in deg "
                       f"(got {args.guess_a_star:g})")
    if args.max_iter < 1:
        raise UvgError(f"--max-iter must be >= 1 (got {args.max_iter})")
    settings = ToptSettings(speed=args.speed, passes=_passes(args.passes),
                            max_iter=args.max_iter)
    params = params_mod.load(args.params)
    model = BipedModel(params)
    output = Path(args.output)
    if not output.parent.is_dir():
        raise UvgError(f"{output}: directory {output.parent} does not exist")
    if args.guess:
        guess = load(args.guess, params).as_guess()
        guess.source = f"trajectory file {args.guess}"
    else:
        guess = uvg_seed(model, math.radians(args.guess_a_star))[0]
    if not args.json:
        print(f"TOPT at {args.speed:g} m/s for {params.name}, passes "
              f"{', '.join(map(str, settings.passes))}; guess: {guess.source}", flush=True)

    def progress(sol):
        if not args.json:
            p = sol.passes[-1]
            print(f"  pass N={p.N}: {p.status}, {p.iterations} iterations, "
                  f"{p.solve_time_s:.1f} s, cost {p.cost:.5g}", flush=True)

    sol = solve_topt(model, settings, guess, verbose=args.verbose, on_pass=progress)
    out = {**sol.summary(), "guess": guess.source, "params": str(args.params),
           "design": params.name}
    if not sol.success:
        out["output"] = None
        message = (f"TOPT failed in pass N={sol.N}: IPOPT {status_words(sol.status)}; "
                   f"no trajectory written to {output}")
        if args.json:
            print(json.dumps(plain(out), allow_nan=False))
        print(f"uvg-ros topt: {message}", file=sys.stderr)
        return 1
    out["periodicity_residual"] = periodicity_residual(model, sol)
    if not args.no_check:
        out["open_loop"] = asdict(open_loop_check(model, sol))
    save(sol, output)
    out["output"] = str(output)
    if args.json:
        print(json.dumps(plain(out), allow_nan=False))
    else:
        _print_result(out)
    return 0


def _print_result(o: dict):
    times = ", ".join(f"{t:.1f}" for t in o["solve_time_s"])
    print(f"status                    {o['status']}")
    print(f"speed_mps                 {o['speed_mps']:.4f}")
    print(f"step_period_s             {o['step_period_s']:.4f}")
    print(f"cost                      {o['cost']:.6g}  (integral of |tau|^2, N^2 m^2 s)")
    print(f"max_constraint_violation  {o['max_constraint_violation']:.2e}")
    print(f"max_collocation_defect    {o['max_collocation_defect']:.2e}")
    print(f"periodicity_residual      {o['periodicity_residual']:.2e}  (through the "
          "simulator's impact)")
    print(f"cot_open_loop             {o['cot_open_loop']:.4f}")
    print(f"solve_time_s              {times}  (per pass)")
    ol = o.get("open_loop")
    if ol:
        end = (f"heelstrike at {ol['heelstrike_s']:.4f} s" if ol["heelstrike_s"] is not None
               else f"{ol['status']} at {ol['end_s']:.3f} s: {ol['detail']}")
        err = ol["max_angle_error_deg"]
        print(f"open loop, one step       {end} (planned {ol['planned_heelstrike_s']:.4f} s); "
              f"max angle error {err:.2f} deg" if err is not None else "")
    print(f"written                   {o['output']}")
