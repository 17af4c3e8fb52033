"""``uvg-ros torso`` and ``uvg-ros walk``: the UVG torso design and level-ground walks.

The torso design and UVG walks start from the passive reference gait at ``--a-star``
(found, or re-verified from the seed cache, by Newton); a* >= 0 or a slope without a
passive gait is refused with the reason, since UVG can only replicate a gait that
exists; an unstable passive gait gives a warning line (``_gait_at``). An NMPC walk
(``--controller nmpc``) starts on its TOPT ``--trajectory``. Both controllers walk
through ``gait.walk.walk``; the model is built once here.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from uvg_ros import progress
from uvg_ros.cli import stopping
from uvg_ros.control.nmpc import NmpcController, NmpcSettings
from uvg_ros.control.uvg import UvgSettings, uvg_settings_from
from uvg_ros.errors import UvgError
from uvg_ros.gait.nmpc_walk import walk_nmpc
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.poincare import GaitNotFound
from uvg_ros.gait.walk import (
    partial_trajectory,
    report,
    uvg_limit_cycle,
    uvg_setup,
    verified_passive_gait,
    walk,
)
from uvg_ros.io.jsonsafe import plain
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import MOTOR_NAMES
from uvg_ros.optim import trajectory_file
from uvg_ros.report.plots import torso_equilibrium, walk_plot_paths, walk_plots
from uvg_ros.ros import node_params
from uvg_ros.ros.output_paths import check_directory, check_file

CONTROLLERS = ("uvg", "nmpc")
#: Exit code of a walk stopped by a signal (as ``cli.main``'s).
EXIT_STOPPED = 130


def _gait_at(params_file, reference, a_star_deg):
    """The passive gait of the passive reference model at ``a_star_deg`` and the warning
    lines to show with it.

    a* >= 0 is an error: on a level or uphill slope gravity does no net work on a passive
    walker, so there is no gait for UVG to replicate. No gait at a* is an error for the
    same reason. An unstable gait is only a warning: UVG replicates it as it is (the
    walk starts on it and leaves it as perturbations grow; its torso design is defined),
    which is worth studying but not what a user normally wants."""
    if not math.isfinite(a_star_deg):
        raise UvgError(f"--a-star must be a finite number of deg (got {a_star_deg})")
    if a_star_deg >= 0:
        raise UvgError(f"--a-star must be negative, a downhill virtual slope (got "
                       f"{a_star_deg:g} deg): on a level or uphill slope there is no "
                       "passive gait for UVG to replicate")
    scan_hint = f"`uvg-ros passive --params {params_file} --scan` reports the range"
    try:
        gait = verified_passive_gait(reference, math.radians(a_star_deg))
    except GaitNotFound as err:
        raise UvgError(f"a* = {a_star_deg:g} deg is outside this design's passive range: "
                       f"{err}; {scan_hint}") from None
    warnings = []
    if not gait.stable:
        warnings.append(
            f"a* = {a_star_deg:g} deg is outside this design's stable passive range: the "
            f"passive gait there has max |eigenvalue| {max(abs(gait.eigenvalues)):.3f} >= 1, "
            f"so the UVG gait that replicates it is unstable too; {scan_hint}")
    for line in warnings:
        print(f"uvg-ros: warning: {line}", file=sys.stderr, flush=True)
    return gait, warnings


# ------------------------------------------------------------------------------- torso
def uvg_settings_arguments(parser):
    parser.add_argument("--torso-damping", dest="torso_damping", type=float, metavar="NMS",
                        help="UVG torso damping gain (N m s/rad; 0: the paper's law); "
                        "default: the uvg_controller's torso_damping in --uvg-params")
    parser.add_argument("--uvg-params", dest="uvg_params", metavar="FILE",
                        help="parameter file of `uvg-ros run` to take the UVG settings "
                        "from (default: uvg.yaml beside --params; none: the paper's law)")


def uvg_settings(args) -> tuple[UvgSettings, str | None]:
    """The UVG settings of a CLI command and where they came from: --torso-damping,
    else the ``uvg_controller`` values of --uvg-params (or of the uvg.yaml beside
    --params), else the defaults (the paper's law)."""
    if args.uvg_params:
        path: Path | None = node_params.resolve_data_file(args.uvg_params)
    else:  # the run file of the design's directory (config/uvg.yaml for config/biped.yaml)
        beside = Path(args.params).parent / "uvg.yaml"
        path = beside if beside.is_file() else None
    values = node_params.check_run_file(path).values.get("uvg_controller", {}) \
        if path is not None else {}
    if args.torso_damping is not None:
        if not math.isfinite(args.torso_damping) or args.torso_damping < 0:
            raise UvgError(f"--torso-damping must be a finite number >= 0 (got "
                           f"{args.torso_damping:g} N m s/rad)")
        return UvgSettings(torso_damping=args.torso_damping), "--torso-damping"
    return uvg_settings_from(values), None if path is None else str(path)


def torso_arguments(parser):
    parser.add_argument("--params", required=True, metavar="FILE", help="biped YAML")
    parser.add_argument("--a-star", dest="a_star", type=float, required=True, metavar="DEG",
                        help="virtual slope a* (deg, negative), inside the passive range")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="PNG", help="write Fig. 3a (u_c and w_c vs th_c)")
    uvg_settings_arguments(parser)


def _draw(plot_option: str, draw):
    """``draw()``, the plots of ``--plot plot_option``; a file that cannot be written is
    one UvgError line naming it (the results are printed already)."""
    try:
        return draw()
    except OSError as err:
        what = Path(err.filename).name if err.filename else "a plot"
        raise UvgError(f"--plot {plot_option}: cannot write {what} "
                       f"({err.strerror or err})") from None


def torso(args) -> int:
    if args.plot:
        check_file(args.plot, "--plot")  # before the work, not after it
    params = params_mod.load(args.params)
    settings, source = uvg_settings(args)
    gait, warnings = _gait_at(args.params, passive_model(params), args.a_star)
    if params.torso is None:
        raise UvgError("the design has no torso (add a torso: mass, com, inertia, length)")
    active = BipedModel(params)
    setup = uvg_setup(active, gait, settings)
    analysis = setup.torso
    assert analysis is not None  # the design has a torso
    closed = closed_loop(active, setup)
    out = {"a_star_deg": args.a_star, "torso_damping": settings.torso_damping,
           "uvg_settings_from": source, **analysis.summary(), **closed,
           "warnings": warnings}
    if args.plot:
        out["plot"] = args.plot
    # The results first, the plot after: a plot that fails loses none of them.
    if args.json:
        print(json.dumps(plain(out), allow_nan=False), flush=True)
    else:
        _print_torso(out, params.name, settings, source, analysis, closed)
    if args.plot:
        _draw(args.plot, lambda: torso_equilibrium(params, analysis, args.plot))
        if not args.json:
            print(f"  wrote {args.plot}")
    return 0


def _print_torso(out, name, settings, source, analysis, closed):
    print(f"torso of {name} at a* = {out['a_star_deg']:g} deg (torso damping "
          f"{settings.torso_damping:g} N m s/rad, from {source or 'the defaults'})")
    print(f"  u_c = -(u1f + u2f): mean {analysis.u_c_mean:.4f}, min {analysis.u_c_min:.4f}, "
          f"max {analysis.u_c_max:.4f} N m")
    print(f"  m_c g r_c = {analysis.gravity_torque_max:.4f} N m (margin "
          f"{analysis.margin:.2f} x max |u_c|)")
    print(f"  equilibria: {math.degrees(analysis.theta_stable):+.2f} deg (stable), "
          f"{math.degrees(analysis.theta_unstable):+.2f} deg (unstable)")
    if closed["closed_loop_eigenvalues_abs"] is None:
        print(f"  closed loop: {closed['closed_loop_failure']}")
    else:
        eig = " ".join(f"{e:.4f}" for e in closed["closed_loop_eigenvalues_abs"][:4])
        print(f"  closed-loop |eigenvalues| {eig} ... (UVG on level ground, torso "
              "included)", flush=True)


def closed_loop(active: BipedModel, setup) -> dict:
    """The UVG closed loop's period-one gait on level ground from ``setup``'s start
    (``gait.walk.uvg_limit_cycle``: Newton on the controlled step map, torso included)
    as JSON fields: its eigenvalue moduli (largest first), speed and period; when Newton
    fails, null eigenvalues and the reason."""
    try:
        with progress.activity("UVG closed-loop limit cycle"):
            cycle = uvg_limit_cycle(active, setup)
    except GaitNotFound as err:
        return {"closed_loop_eigenvalues_abs": None, "closed_loop_failure": str(err)}
    return {"closed_loop_eigenvalues_abs": sorted((float(abs(e)) for e in cycle.eigenvalues),
                                                  reverse=True),
            "closed_loop_speed_mps": cycle.speed,
            "closed_loop_step_period_s": cycle.step_period,
            "closed_loop_failure": None}


# -------------------------------------------------------------------------------- walk
def walk_arguments(parser):
    parser.add_argument("--params", required=True, metavar="FILE", help="biped YAML")
    parser.add_argument("--controller", choices=CONTROLLERS, default="uvg",
                        help="uvg (closed form) or nmpc (tracks a TOPT trajectory)")
    parser.add_argument("--a-star", dest="a_star", type=float, default=-0.6, metavar="DEG",
                        help="UVG virtual slope a* (deg, default -0.6)")
    parser.add_argument("--trajectory", metavar="PATH",
                        help="nmpc: the TOPT trajectory file to track")
    parser.add_argument("--nmpc-economic", type=float, default=0.0, metavar="W",
                        help="nmpc: weight of the absolute motor work in its stage cost "
                             "(1/J; default 0, tracking only, as the benchmark's)")
    parser.add_argument("--steps", type=int, default=10, help="steps to walk (default 10)")
    parser.add_argument("--initial", metavar="JSON",
                        help="initial state: JSON object with q, dq (full coordinates) "
                             "and stance; default: the passive fixed point")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="DIR", help="write Figs. 2, 3a and 6-style PNGs")
    parser.add_argument("--from-rest", dest="from_rest", action="store_true",
                        help="start in static double support and follow --command "
                             "(initiation, UVG, stopping: docs/robot.md)")
    parser.add_argument("--command", metavar="SCHEDULE",
                        help='--from-rest: speeds and stops at sim seconds, e.g. '
                             '"0.30@0 0.40@8 stop@16"')
    parser.add_argument("--plans", metavar="DIR",
                        help="--from-rest: directory of the initiation and stopping plans "
                             "(default: config/; benchmarks/rest_to_rest.py --plan makes "
                             "them)")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="--from-rest: sim seconds to run (default: until at rest "
                             "after a final stop, else the last command + 30 s)")
    uvg_settings_arguments(parser)


def _rest_walk(args) -> int:
    """``walk --from-rest``: the schedule from standing to standing, phases in its JSON."""
    from uvg_ros.control.modes import parse_schedule
    from uvg_ros.gait.from_rest import rest_walk
    from uvg_ros.gait.rest import rest_plans
    from uvg_ros.gait.speed_table import speed_table

    if not args.command:
        raise UvgError("--from-rest needs --command SCHEDULE, e.g. \"0.30@0 stop@10\"")
    if args.controller != "uvg" or args.trajectory or args.initial:
        raise UvgError("--from-rest walks its own modes: leave out --controller nmpc, "
                       "--trajectory and --initial")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UvgError(f"--duration must be > 0 s (got {args.duration})")
    requests = parse_schedule(args.command)
    params = params_mod.load(args.params)
    if params.torso is None:
        raise UvgError(f"{args.params}: the active biped needs a torso (eqs. 10-13)")
    active = BipedModel(params)
    settings, _ = uvg_settings(args)
    a_star = math.radians(args.a_star)
    plans = rest_plans(active, a_star, settings, args.plans)
    table = speed_table(active, settings)
    walked = rest_walk(active, table, plans, requests, args.duration, settings)
    out = rest_summary(walked)
    if args.json:
        print(json.dumps(plain(out), allow_nan=False), flush=True)
    else:
        _print_rest(out)
    return 0 if walked.status == "done" else 1


def rest_summary(walked) -> dict:
    """The JSON of a walk from rest: status, final speed and mode, phases, switches,
    refusals, the hand-overs' torque jumps."""
    failure = walked.failure
    return {
        "controller": "from_rest", "status": walked.status,
        "detail": None if failure is None else f"{failure.kind} at {failure.time:.3f} s: "
                                               f"{failure.detail}",
        "final_mode": walked.final_mode, "final_speed_mps": walked.final_speed,
        "duration_s": float(walked.trajectory.t[-1]) if len(walked.trajectory.t) else 0.0,
        "steps_completed": len(walked.steps),
        "phases": [{"mode": p.name, "start": p.start_s, "end": p.end_s, "steps": p.steps,
                    "cot": p.cot, "energy_j": p.energy_j, "mean_speed_mps": p.mean_speed,
                    "target_speed_mps": p.target_speed,
                    "peak_torque_nm": list(p.peak_torque_nm)} for p in walked.metrics],
        "switches": [{"time_s": s.time_s, "step": s.step, "from": s.from_mode,
                      "to": s.to_mode, "target_speed_mps": s.target_speed,
                      "reason": s.reason} for s in walked.switches],
        "refusals": [{"time_s": r.time_s, "request": str(r.request), "reason": r.reason}
                     for r in walked.refusals],
        "handover_torque_jump_nm": walked.handover_jumps}


def _print_rest(s):
    print(f"walk from rest: {s['status']} after {s['steps_completed']} steps, "
          f"{s['duration_s']:.2f} s, ending {s['final_mode']} at "
          f"{s['final_speed_mps']:.2e} m/s" + (f" ({s['detail']})" if s["detail"] else ""))
    for p in s["phases"]:
        cot = "n/a" if p["cot"] is None or not math.isfinite(p["cot"]) else f"{p['cot']:.4f}"
        print(f"  {p['mode']:10s} {p['start']:7.3f} .. {p['end']:7.3f} s  "
              f"{p['steps']:3d} steps  COT {cot}")
    for r in s["refusals"]:
        print(f"  refused {r['request']}: {r['reason']}")
    for name, jump in s["handover_torque_jump_nm"].items():
        print(f"  torque jump {name}: {jump:.3f} N m")
    sys.stdout.flush()


def _read_initial(path, n):
    try:
        data = json.loads(Path(path).read_text())
        q, dq = np.array(data["q"], float), np.array(data["dq"], float)
        stance = int(data.get("stance", 1))
    except FileNotFoundError:
        raise UvgError(f"{path}: no such initial-state file") from None
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise UvgError(f"{path}: not an initial state ({err}); need {{q, dq, stance}}") from None
    if q.shape != (n,) or dq.shape != (n,) or stance not in (1, 2):
        raise UvgError(f"{path}: q and dq must have {n} entries and stance be 1 or 2")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
        raise UvgError(f"{path}: q and dq must be finite")
    return q, dq, stance


def _nmpc_walk(args, active, params, initial):
    """The NMPC walk's report, or the exit code of a stopped one (``_stopped``)."""
    if not args.trajectory:
        raise UvgError("--controller nmpc needs --trajectory PATH (a file from "
                       "uvg-ros topt)")
    if not (math.isfinite(args.nmpc_economic) and args.nmpc_economic >= 0):
        raise UvgError(f"--nmpc-economic must be a weight >= 0 (got "
                       f"{args.nmpc_economic})")
    controller = NmpcController(active, trajectory_file.load(args.trajectory, params),
                                NmpcSettings(economic_weight=args.nmpc_economic))
    try:
        return walk_nmpc(active, controller, args.steps, initial,
                         reference_file=args.trajectory)
    except stopping.Stopped as stop:
        return _stopped(args, stop, lambda traj: report(active, traj, settle_steps=0), [])


def _uvg_walk(args, active, params, initial):
    """(the UVG walk's report or a stopped one's exit code, torso design, warnings)."""
    if args.trajectory:
        raise UvgError("--trajectory goes with --controller nmpc")
    settings, _ = uvg_settings(args)
    gait, warnings = _gait_at(args.params, passive_model(params), args.a_star)
    setup = uvg_setup(active, gait, settings)
    try:
        traj = walk(active, setup.controller(), initial or setup.initial, args.steps)
    except stopping.Stopped as stop:
        code = _stopped(args, stop, lambda t: report(active, t, setup.gait.slope, setup.gait),
                        warnings)
        return code, setup.torso, warnings
    return report(active, traj, setup.gait.slope, setup.gait), setup.torso, warnings


def walk_command(args) -> int:
    if args.from_rest:
        return _rest_walk(args)
    if args.command or args.plans or args.duration is not None:
        raise UvgError("--command, --plans and --duration go with --from-rest")
    if args.steps < 1:
        raise UvgError(f"--steps must be >= 1 (got {args.steps})")
    if args.plot:
        check_directory(args.plot, "--plot")  # before the walk, not after it
    params = params_mod.load(args.params)
    if params.torso is None:
        raise UvgError(f"{args.params}: the active biped needs a torso (eqs. 10-13)")
    active = BipedModel(params)
    initial = _read_initial(args.initial, active.n) if args.initial else None
    if args.controller == "nmpc":
        torso, warnings = None, []
        result = _nmpc_walk(args, active, params, initial)
    else:
        result, torso, warnings = _uvg_walk(args, active, params, initial)
    if isinstance(result, int):  # stopped by a signal, the finished steps reported
        return result
    rep = result
    out = {"controller": args.controller, "a_star_deg": args.a_star, **rep.summary(),
           "warnings": warnings}
    if args.plot:
        out["plots"] = [str(p) for p in walk_plot_paths(args.plot, torso is not None)]
    # The results first, the plots after: a plot that fails loses none of them.
    if args.json:
        print(json.dumps(plain(out), allow_nan=False), flush=True)
    else:
        _print_walk(out)
        sys.stdout.flush()
    if args.plot:
        try:
            written = _draw(args.plot, lambda: walk_plots(active, rep, torso, args.plot))
        except stopping.Stopped as stop:
            print(f"uvg-ros walk: {stop} while drawing the plots; the results above are "
                  "complete", file=sys.stderr)
            return EXIT_STOPPED
        if not args.json:
            for path in written:
                print(f"  wrote {path}")
    return 0 if rep.status == "ok" else 1


def _stopped(args, stop: stopping.Stopped, make_report, warnings) -> int:
    """A walk stopped by a signal: the whole steps it walked reported as a walk is (no
    plots), the one line, exit 130; nothing when no step was finished."""
    traj = partial_trajectory(stop)
    if traj is None:
        raise stop
    out = {"controller": args.controller, "a_star_deg": args.a_star,
           **make_report(traj).summary(), "status": "stopped", "warnings": warnings}
    if args.json:
        print(json.dumps(plain(out), allow_nan=False), flush=True)
    else:
        _print_walk(out)
        sys.stdout.flush()
    print(f"uvg-ros walk: {stop} after {len(traj.steps)} steps; the results above are of "
          "those", file=sys.stderr)
    return EXIT_STOPPED


def _print_walk(s):
    print(f"{s['controller']} walk on level ground: {s['status']} after "
          f"{s['steps_completed']} steps" + (f" ({s['detail']})" if s["detail"] else ""))
    for key, unit in (("speed_mps", "m/s"), ("step_period_s", "s"), ("cot", ""),
                      ("cot_theory", "(sin|a*|)"), ("replication_error_deg", "deg")):
        value = s.get(key)
        text = "n/a" if value is None else f"{value:.4f}"
        print(f"  {key:22s} {text} {unit}")
    clearance = s.get("min_clearance_m")
    if clearance is not None:
        print(f"  {'min_clearance_m':22s} {clearance:.5f} m (swing foot, "
              "metrics.clearance)")
    if s["torso_deg"]:
        t = s["torso_deg"]
        print(f"  torso deg              mean {t['mean']:.2f}, min {t['min']:.2f}, "
              f"max {t['max']:.2f}")
    print("  max |torque| N m       " + ", ".join(
        f"{m} {s['max_torque_nm'][m]:.3f}" for m in MOTOR_NAMES))

