"""``uvg-ros topt``: trajectory optimisation of one periodic step at a given speed.

Seeds the first pass with a UVG walk (``uvg_seed``, Algorithm 1 lines 9-13) or a
trajectory file, runs the passes, checks the result against the simulator and writes
the trajectory file only after a successful solve.
"""

from __future__ import annotations

import json
import math
import signal
import sys
from dataclasses import asdict
from pathlib import Path

from uvg_ros.cli.arguments import add_params
from uvg_ros.errors import UvgError
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.walk import report, uvg_setup, verified_passive_gait, walk
from uvg_ros.io.jsonsafe import plain
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.optim.guess import guess_from_trajectory, step_speed
from uvg_ros.optim.multistart import solve_best
from uvg_ros.optim.problem import OBJECTIVES
from uvg_ros.optim.solution import Guess, ToptError, ToptSettings, status_words
from uvg_ros.optim.stop import ToptInterrupted, clear_stop, request_stop
from uvg_ros.optim.trajectory_file import load, save
from uvg_ros.optim.verify import open_loop_check, periodicity_residual
from uvg_ros.ros.output_paths import check_file

#: Virtual slope (deg) of the UVG walk that seeds TOPT by default: near the shallow end
#: of the passive range (config/biped.yaml: stable from -0.362 deg, 0.245 m/s at -0.40;
#: config/biped_v1.yaml: from -0.319 deg, 0.41 m/s), a slow UVG gait near the paper's
#: v = 0.3 m/s (Algorithm 1, lines 9-13).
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


#: The a* range (deg) searched for UVG's step at a requested speed: inside the stable
#: passive range of both designs (config/biped.yaml: 0.245 .. 0.323 m/s, the paper's
#: 0.30 inside; config/biped_v1.yaml, -0.319 .. -0.750 deg, whose passive search from
#: scratch finds no gait at -0.70 or -0.75: 0.41 .. 0.52 m/s).
UVG_A_STAR_RANGE_DEG = (-0.40, -0.65)


def uvg_step_at_speed(model: BipedModel, speed: float, tol: float = 1e-7,
                      a_range=UVG_A_STAR_RANGE_DEG, max_walks: int = 12):
    """(a* deg, Guess) of UVG's step whose speed is ``speed`` (m/s, to ``tol``): a
    secant search on a* (UVG's speed rises with |a*|) between the ends of ``a_range``
    (deg); None where UVG does not walk at that speed (outside the speeds of the range's
    ends, or a walk fails)."""

    def at(a_deg):
        try:
            guess = uvg_seed(model, math.radians(a_deg))[0]
        except UvgError:   # no passive gait there, or the walk failed
            return None
        return guess, step_speed(model, guess) - speed

    lo = at(a_range[0])
    if lo is None or lo[1] > tol:
        return None
    hi = at(a_range[1])
    if hi is None or hi[1] < -tol:
        return None
    points = [(a_range[0], *lo), (a_range[1], *hi)]
    for _ in range(max_walks):
        (a0, _, f0), (a1, _, f1) = points[-2], points[-1]
        best = min(points, key=lambda p: abs(p[2]))
        if abs(best[2]) <= tol:
            return best[0], best[1]
        a = a1 - f1 * (a1 - a0) / (f1 - f0) if f1 != f0 else 0.5 * (a0 + a1)
        a = min(max(a, a_range[1]), a_range[0])
        found = at(a)
        if found is None:
            return None
        points.append((a, *found))
    best = min(points, key=lambda p: abs(p[2]))
    return (best[0], best[1]) if abs(best[2]) <= tol else None


def add_arguments(parser):
    """``uvg-ros topt``: options."""
    add_params(parser)
    parser.add_argument("--speed", type=float, metavar="V",
                        help="walking speed (m/s), eq. 20 (default with --uvg-a-star: "
                             "the speed of UVG's step there)")
    parser.add_argument("--uvg-a-star", type=float, metavar="DEG",
                        help="UVG's step at this a* (deg) seeds TOPT and is the "
                             "optimality self-check's reference (its J is cost_uvg); "
                             "TOPT solves at that step's speed")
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
    parser.add_argument("--periods", default="", metavar="T1,T2,..",
                        help="multi-start: also solve the first pass with T fixed at "
                             "each of these (s) and start a free solve from the best "
                             "(J and COT against T in the output's starts)")
    parser.add_argument("--objective", choices=OBJECTIVES, default=ToptSettings.objective,
                        help="what TOPT minimises: effort, the integral of |tau|^2 (eq. "
                             "16, the paper's); cot, eq. 25 itself (absolute motor work "
                             "over M g distance) plus --cot-regulariser times the effort "
                             f"(default {ToptSettings.objective})")
    parser.add_argument("--cot-regulariser", type=float,
                        default=ToptSettings.cot_regulariser, metavar="EPS",
                        help="weight of the effort in the cot objective (default "
                             f"{ToptSettings.cot_regulariser:g})")
    parser.add_argument("--clearance", type=float, default=ToptSettings.clearance,
                        metavar="M", help="peak of the swing clearance floor, eq. 21 (m, "
                        f"default {ToptSettings.clearance:g}), held on the plan's "
                        "interpolant; every gait's clearance is measured against the "
                        "same floor (min_clearance_m)")
    parser.add_argument("--no-knee-strike", action="store_true",
                        help="the swing knee lands on its cap at rest before the "
                             "heelstrike only (default: it may also strike the cap at "
                             "the heelstrike, locked in the impact as the simulator does)")
    parser.add_argument("--period-bounds", default=None, metavar="LO,HI",
                        help="bounds c on the step period T (s, default "
                             f"{ToptSettings.period_bounds[0]:g},"
                             f"{ToptSettings.period_bounds[1]:g})")
    parser.add_argument("--max-iter", type=int, default=ToptSettings.max_iter, metavar="K",
                        help=f"IPOPT iterations per pass (default {ToptSettings.max_iter})")
    parser.add_argument("--no-schedule-search", action="store_true",
                        help="keep each start's rigid-cap schedule (no local search on it "
                             "after each pass: up to ~10x faster, J up to 36 %% higher)")
    parser.add_argument("--no-uvg-check", action="store_true",
                        help="with --speed: do not look for UVG's step at that speed (a "
                             "secant search on a* in "
                             f"{UVG_A_STAR_RANGE_DEG[0]:g}..{UVG_A_STAR_RANGE_DEG[1]:g} deg, "
                             "a few 4 s walks) for the self-check and as a seed")
    parser.add_argument("--no-check", action="store_true",
                        help="skip the open-loop re-simulation of the result")
    parser.add_argument("--verbose", action="store_true", help="print IPOPT's iterations")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def parse_passes(text: str) -> tuple:
    """``--passes N1,N2,..``: collocation intervals per pass (each >= 2)."""
    try:
        passes = tuple(int(p) for p in text.split(","))
    except ValueError:
        raise UvgError(f"--passes must be integers separated by commas (got {text!r})") \
            from None
    if not passes or min(passes) < 2:
        raise UvgError(f"--passes: every pass needs N >= 2 intervals (got {text!r})")
    return passes


def _floats(text: str, option: str) -> tuple:
    try:
        values = tuple(float(p) for p in text.split(",") if p.strip())
    except ValueError:
        raise UvgError(f"{option} must be numbers separated by commas (got {text!r})") \
            from None
    if not all(math.isfinite(v) and v > 0 for v in values):
        raise UvgError(f"{option}: every value must be a positive number of s (got {text!r})")
    return values


def _check_args(args):
    """UvgError naming the first unusable option."""
    if args.speed is None and args.uvg_a_star is None:
        raise UvgError("give --speed V, or --uvg-a-star DEG to solve at UVG's speed there")
    if args.speed is not None and not (math.isfinite(args.speed) and args.speed > 0):
        raise UvgError(f"--speed must be a positive number of m/s (got {args.speed})")
    if args.uvg_a_star is not None and not (math.isfinite(args.uvg_a_star)
                                            and args.uvg_a_star < 0):
        raise UvgError(f"--uvg-a-star must be negative, a downhill virtual slope in deg "
                       f"(got {args.uvg_a_star:g})")
    if not (math.isfinite(args.guess_a_star) and args.guess_a_star < 0):
        raise UvgError(f"--guess-a-star must be negative, a downhill virtual slope in deg "
                       f"(got {args.guess_a_star:g})")
    if args.max_iter < 1:
        raise UvgError(f"--max-iter must be >= 1 (got {args.max_iter})")
    if not (math.isfinite(args.clearance) and args.clearance >= 0):
        raise UvgError(f"--clearance must be >= 0 m (got {args.clearance:g})")
    if not (math.isfinite(args.cot_regulariser) and args.cot_regulariser >= 0):
        raise UvgError(f"--cot-regulariser must be >= 0 (got {args.cot_regulariser:g})")


def _period_bounds(args) -> tuple:
    if args.period_bounds is None:
        return ToptSettings.period_bounds
    bounds = _floats(args.period_bounds, "--period-bounds")
    if len(bounds) != 2 or bounds[0] > bounds[1]:
        raise UvgError(f"--period-bounds must be LO,HI with LO <= HI (got "
                       f"{args.period_bounds!r})")
    return bounds


def _starts(args, model, params):
    """(speed, seeds, UVG's step or None) from the options."""
    seeds, uvg = [], None
    speed = args.speed
    if args.uvg_a_star is not None:
        uvg = uvg_seed(model, math.radians(args.uvg_a_star))[0]
        uvg_speed = step_speed(model, uvg)
        speed = uvg_speed if speed is None else speed
        if abs(speed - uvg_speed) > 1e-6:
            raise UvgError(f"--speed {speed:g} is not the speed of UVG's step at a* = "
                           f"{args.uvg_a_star:g} deg ({uvg_speed:.6f} m/s); omit --speed")
    if uvg is None and not args.no_uvg_check:
        found = uvg_step_at_speed(model, speed)
        if found is not None:
            uvg = found[1]
    if args.guess:
        guess = load(args.guess, params).as_guess()
        guess.source = f"trajectory file {args.guess}"
        seeds.append(guess)
    elif uvg is None:
        seeds.append(uvg_seed(model, math.radians(args.guess_a_star))[0])
    return speed, seeds, uvg


def run(args) -> int:
    """``uvg-ros topt``: 0 solved, checked and written, 1 the solve failed or is not
    optimal (nothing written), 2 bad input, 130 stopped by SIGINT or SIGTERM (nothing
    written)."""
    _check_args(args)
    handlers = {sig: signal.signal(sig, _stop_on_signal)
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _run(args)
    except ToptInterrupted as stop:
        print(f"uvg-ros topt: {stop}; no trajectory written to {args.output}",
              file=sys.stderr)
        return 130
    finally:
        clear_stop()
        for sig, handler in handlers.items():
            signal.signal(sig, handler)


def _stop_on_signal(signum, frame):
    # IPOPT runs in C: the handler only sets the flag its iteration callback reads
    request_stop(f"stopped by {signal.Signals(signum).name}")


def _run(args) -> int:
    passes, periods = parse_passes(args.passes), _floats(args.periods, "--periods")
    bounds = _period_bounds(args)
    params = params_mod.load(args.params)
    model = BipedModel(params)
    output = Path(args.output)
    check_file(output, "-o")  # before the solve, not at the write after it
    speed, seeds, uvg = _starts(args, model, params)
    settings = ToptSettings(speed=speed, passes=passes, max_iter=args.max_iter,
                            period_bounds=tuple(bounds), clearance=args.clearance,
                            objective=args.objective,
                            cot_regulariser=args.cot_regulariser,
                            knee_strike=not args.no_knee_strike,
                            schedule_search=not args.no_schedule_search)
    sources = "; ".join(g.source for g in seeds + ([uvg] if uvg else []))
    if not args.json:
        print(f"TOPT ({settings.objective}) at {speed:.6g} m/s for {params.name}, passes "
              f"{', '.join(map(str, settings.passes))}, clearance floor "
              f"{settings.clearance:g} m; starts: {sources}"
              + (f"; T fixed at {', '.join(map(str, periods))} s" if periods else ""),
              flush=True)

    def progress(sol):
        if not args.json:
            p = sol.passes[-1]
            print(f"  pass N={p.N}: {p.status}, {p.iterations} iterations, "
                  f"{p.solve_time_s:.1f} s, cost {p.cost:.5g}", flush=True)

    sol = solve_best(model, settings, seeds, uvg, periods, verbose=args.verbose,
                     on_pass=progress)
    return _finish(args, model, params, sol, output)


def _finish(args, model, params, sol, output) -> int:
    """Report the solution; check and write it if it succeeded."""
    out = {**sol.summary(), "guess": sol.guess, "params": str(args.params),
           "design": params.name}
    if not sol.success:
        out["output"] = None
        message = (f"TOPT failed in pass N={sol.N}: {status_words(sol.status)}; "
                   f"no trajectory written to {output}")
        if args.json:
            print(json.dumps(plain(out), allow_nan=False))
        print(f"uvg-ros topt: {message}", file=sys.stderr)
        return 1
    out["periodicity_residual"] = periodicity_residual(model, sol)
    if not args.no_check:
        out["open_loop"] = asdict(open_loop_check(model, sol))
        out["open_loop"]["note"] = ("expected: an open-loop replay drifts off a solved "
                                    "step (the stance is unstable without feedback; "
                                    "NMPC tracks it)")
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
    unit = ("integral of |tau|^2, N^2 m^2 s" if o["objective"] == "effort" else
            "eq. 25 plus the regulariser")
    print(f"objective                 {o['objective']}")
    print(f"cost                      {o['cost']:.6g}  ({unit})")
    print(f"max_constraint_violation  {o['max_constraint_violation']:.2e}")
    print(f"max_collocation_defect    {o['max_collocation_defect']:.2e}")
    print(f"periodicity_residual      {o['periodicity_residual']:.2e}  (through the "
          "simulator's impact)")
    print(f"cot_open_loop             {o['cot_open_loop']:.4f}  (eq. 25, absolute power)")
    print(f"cot_net_open_loop         {o['cot_net_open_loop']:.4f}  (net motor work)")
    print(f"min_clearance_m           {o['min_clearance_m']:.5f}  (the highest sine floor "
          "the plan clears)")
    cu = o["cost_uvg"]
    if cu is None:
        print("cost_uvg                  none (no UVG step at this speed)")
    else:
        worst = o["worst_violation"]
        print(f"cost_uvg                  {cu:.6g}  (UVG's step in this objective; eq. 25 "
              f"{o['cot_uvg_step']:.4f}, clearance {o['uvg_check']['min_clearance_m']:.5f}"
              f" m; feasible {o['uvg_step_feasible']}, worst violation "
              f"{worst['group']} {worst['value']:.2e})")
    a = o["energy_audit"]
    print(f"energy audit              net motor work {a['motor_work_net']:.4f} J = impact "
          f"{a['impact_loss']:.4f} + caps {a['kneecap_dissipation']:.4f} + dE "
          f"{a['energy_change']:.1e}; residual {o['energy_audit_residual']:.2%} of "
          f"{a['motor_work_abs']:.4f} J absolute")
    for st in o["starts"]:
        print(f"  start {st['start']}: {st['status']}, J {st['cost']:.5g}, T "
              f"{st['step_period_s']:.4f} s, COT {st['cot_open_loop']:.4f} / net "
              f"{st['cot_net_open_loop']:.4f}")
    print(f"solve_time_s              {times}  (per pass)")
    ol = o.get("open_loop")
    if ol:
        end = (f"heelstrike at {ol['heelstrike_s']:.4f} s" if ol["heelstrike_s"] is not None
               else f"{ol['status']} at {ol['end_s']:.3f} s: {ol['detail']}")
        err = ol["max_angle_error_deg"]
        print(f"open loop, one step       {end} (planned {ol['planned_heelstrike_s']:.4f} s); "
              f"max angle error {err:.2f} deg" if err is not None else "")
        print(f"                          {ol['note']}")
    print(f"written                   {o['output']}")
