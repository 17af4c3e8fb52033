"""One point of the sweep, run by a worker: plain data in, one plain-data row out.

``uvg_point`` walks UVG at a* on level ground (Algorithm 1 lines 2-5); ``topt_nmpc_point``
solves TOPT at a speed from a given seed and tracks the result with NMPC (lines 14-18).
Both measure the same window (``settings.settle_steps`` discarded, then
``settings.steps`` whole steps) with ``window_metrics``, so their figures compare. A
point that cannot be done (no gait, a failed solve, a fall) is a row whose ``status``
names the failure and why; it never raises for that.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from uvg_ros import progress
from uvg_ros.benchmark.settings import BenchmarkSettings
from uvg_ros.control.nmpc import NmpcController, NmpcSettings
from uvg_ros.errors import UvgError
from uvg_ros.gait.nmpc_walk import walk_nmpc
from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.poincare import GaitNotFound
from uvg_ros.gait.walk import uvg_setup, verified_passive_gait, walk
from uvg_ros.metrics.clearance import trajectory_clearance
from uvg_ros.metrics.cot import motor_power
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import fingerprint_sha256, model_fingerprint
from uvg_ros.model.names import MOTOR_NAMES, TORSO, leg_joints
from uvg_ros.optim.guess import guess_from_trajectory, step_speed
from uvg_ros.optim.multistart import solve_best
from uvg_ros.optim.solution import Guess, ToptSettings, status_words
from uvg_ros.optim.trajectory_file import to_json
from uvg_ros.sim.controller import State
from uvg_ros.sim.simulator import Trajectory

#: Models built in this worker process, by design fingerprint (building one costs ~2 s).
_MODELS: dict[str, BipedModel] = {}

#: States timed per UVG point for its cost per update.
TIMED_UPDATES = 500


def model_for(params_data: dict) -> BipedModel:
    """The BipedModel of plain parameter data, built once per worker process."""
    key = fingerprint_sha256(params_data)
    if key not in _MODELS:
        _MODELS[key] = BipedModel(params_mod.from_dict(params_data, "design"))
    return _MODELS[key]


def params_data(model: BipedModel) -> dict:
    """What a worker needs to rebuild ``model``."""
    return model_fingerprint(model.params)


def _stats(values: np.ndarray) -> dict:
    return {"mean": float(np.mean(values)), "min": float(np.min(values)),
            "max": float(np.max(values))}


def window_metrics(model: BipedModel, traj: Trajectory, settings: BenchmarkSettings) -> dict:
    """The figures of steps settle .. settle + steps of ``traj`` (a level-ground walk
    starting at a heelstrike): speed, step period, COT (eq. 25, absolute power), net-work
    COT (signed power), the swing foot's clearance (``metrics.clearance``, m), torso
    angle and each motor's torque {mean, min, max}, and the
    last two steps (one gait cycle) resampled for the figures. {"status": kind, ...}
    when the walk ended before the window did."""
    first, last = settings.settle_steps, settings.settle_steps + settings.steps
    if traj.failure is not None or len(traj.steps) < last:
        failure = traj.failure
        why = f"{failure.kind}: {failure.detail}" if failure else "too few steps"
        return {"status": failure.kind if failure else "short",
                "detail": f"{why} after {len(traj.steps)} of {last} steps"}
    events = [float(traj.t[0])] + [e.time for e in traj.steps]
    t0, t1 = events[first], events[last]
    mask = (traj.t >= t0) & (traj.t <= t1)
    t, q, dq, tau = traj.t[mask], traj.q[mask], traj.dq[mask], traj.tau[mask]
    omega = dq @ model.actuation
    signed = tau * omega
    absolute = np.trapezoid(motor_power(tau, omega).sum(axis=1), t)
    net = np.trapezoid(signed.sum(axis=1), t)
    distance = float(q[-1, 0] - q[0, 0])
    weight = model.params.total_mass * model.params.gravity
    out = {"status": "ok", "detail": "", "speed_mps": distance / (t1 - t0),
           "step_period_s": (t1 - t0) / settings.steps,
           "cot": absolute / (weight * distance), "cot_net": net / (weight * distance),
           "min_clearance_m": trajectory_clearance(model, traj, first, last),
           "torque_Nm": {name: _stats(tau[:, i]) for i, name in enumerate(MOTOR_NAMES)}}
    out["torso_deg"] = _stats(np.degrees(q[:, TORSO])) if model.has_torso else None
    out["trace"] = _trace(events[last - 2], t1, traj, model, settings.trace_samples)
    return out


def _trace(t0: float, t1: float, traj: Trajectory, model: BipedModel, samples: int) -> dict:
    """One gait cycle [t0, t1] (two steps) on a uniform grid: leg 1's femur and knee
    angles and the torso (deg) with their rates (deg/s), for the phase planes (Fig. 6),
    and each motor's signed power (W) over the cycle (Fig. 7)."""
    mask = (traj.t >= t0) & (traj.t <= t1)
    t = traj.t[mask]
    # the heelstrike's two samples (before, after) share a time: keep the later one
    keep = np.append(np.diff(t) > 0, True)
    t, q, dq, tau = t[keep], traj.q[mask][keep], traj.dq[mask][keep], traj.tau[mask][keep]
    grid = np.linspace(t0, t1, samples)
    columns = {"femur": leg_joints(1)[0], "knee": leg_joints(1)[1]}
    if model.has_torso:
        columns["torso"] = TORSO
    trace: dict = {"t_s": (grid - t0).tolist()}
    for name, col in columns.items():
        trace[f"{name}_deg"] = np.degrees(np.interp(grid, t, q[:, col])).tolist()
        trace[f"{name}_rate_deg_s"] = np.degrees(np.interp(grid, t, dq[:, col])).tolist()
    power = tau * (dq @ model.actuation)
    trace["power_W"] = {name: np.interp(grid, t, power[:, i]).tolist()
                        for i, name in enumerate(MOTOR_NAMES)}
    return trace


def _update_time_s(controller, traj: Trajectory, first: int) -> float:
    """Median wall time (s) of one ``controller.torques(state)`` over states of the
    window, as the controller node calls it."""
    start = int(np.searchsorted(traj.t, traj.steps[first - 1].time)) if first else 0
    rows = np.linspace(start, len(traj.t) - 1, min(TIMED_UPDATES, len(traj.t) - start))
    times = []
    for i in rows.astype(int):
        state = State(float(traj.t[i]), traj.q[i], traj.dq[i], int(traj.stance[i]))
        began = time.perf_counter()
        controller.torques(state)
        times.append(time.perf_counter() - began)
    return float(np.median(times))


# ------------------------------------------------------------------- UVG (lines 1-6)
def uvg_point(task: dict, params: dict, settings_data: dict) -> dict:
    """UVG at a* = ``task["a_star_deg"]`` on level ground, its passive reference gait
    found by Newton from ``task["guess"]`` (the scan's nearest fixed point; None: the
    design cache or the heuristic search): the row of results.json's ``uvg`` list (with
    its ``trace`` and the step TOPT may be seeded with, ``seed``)."""
    with progress.silenced():
        return _uvg_point(task["a_star_deg"], task.get("guess"), params, settings_data)


def _uvg_point(a_star_deg: float, guess, params: dict, settings_data: dict) -> dict:
    settings = BenchmarkSettings.from_dict(settings_data)
    active = model_for(params)
    a_star = math.radians(a_star_deg)
    row: dict = {"a_star_deg": a_star_deg, "cot_theory": math.sin(abs(a_star))}
    reference = passive_model(active.params)
    try:
        gait = (find_passive_gait(reference, a_star, guess) if guess is not None
                else verified_passive_gait(reference, a_star))
        setup = uvg_setup(active, gait)
    except (GaitNotFound, UvgError) as err:
        return {**row, "status": "no_gait", "detail": str(err)}
    controller = setup.controller(settings.control_period_s)
    traj = walk(active, controller, setup.initial, settings.settle_steps + settings.steps)
    row.update(window_metrics(active, traj, settings))
    if row["status"] == "ok":
        row["update_us"] = 1e6 * _update_time_s(controller, traj, settings.settle_steps)
        last = guess_from_trajectory(active, traj)
        # TOPT at this step's own speed (eq. 20), so UVG's step is feasible in it
        row["seed_speed_mps"] = step_speed(active, last)
        row["seed_step"] = guess_data(last.times, last.states, last.controls, last.period,
                                      f"UVG a*={a_star_deg:g} deg, "
                                      f"{row['seed_speed_mps']:.4f} m/s")
        row["seed_step"]["kind"] = "uvg"
    return row


# ------------------------------------------------------------ TOPT+NMPC (lines 7-19)
def guess_from_data(data: dict) -> Guess:
    caps, locks = data.get("caps"), data.get("locks")
    return Guess(np.asarray(data["times"], float), np.asarray(data["states"], float),
                 np.asarray(data["controls"], float), float(data["period"]),
                 str(data.get("source", "")),
                 np.asarray(caps, float) if caps is not None else None,
                 np.asarray(locks, bool) if locks is not None else None,
                 data.get("grid"))


def guess_data(times, states, controls, period, source) -> dict:
    return {"times": np.asarray(times).tolist(), "states": np.asarray(states).tolist(),
            "controls": np.asarray(controls).tolist(), "period": float(period),
            "source": source}


def topt_nmpc_point(task: dict, params: dict, settings_data: dict) -> dict:
    """TOPT at ``task["speed"]`` from the starts ``task["seeds"]`` (guess data: UVG's
    step at this speed, or the nearest TOPT solutions on either side), then NMPC
    tracking the best: the row of results.json's ``topt_nmpc`` list, with the
    solution's trajectory file content as ``solution`` (to seed the next speeds and to
    keep) when the solve succeeded."""
    with progress.silenced():
        return _topt_nmpc_point(task, params, settings_data)


def _topt_nmpc_point(task: dict, params: dict, settings_data: dict) -> dict:
    settings = BenchmarkSettings.from_dict(settings_data)
    model = model_for(params)
    speed = float(task["speed"])
    guesses = [guess_from_data(seed) for seed in task["seeds"]]
    uvg = next((g for g, seed in zip(guesses, task["seeds"], strict=True)
                if seed.get("kind") == "uvg"), None)
    others = [g for g in guesses if g is not uvg]
    objective = task.get("objective", "effort")
    row: dict = {"speed_mps": speed, "objective": objective,
                 "seed": "; ".join(g.source for g in guesses)}
    # a retry or a polish (sweep._retry_wave, sweep._polish_wave): neighbouring solutions
    # are the starts, UVG's step (task["check"]) the optimality check's reference only
    check = task.get("check")
    if check is not None:
        uvg = guess_from_data(check)
    for key in ("retry_of", "polish_of"):  # why the sweep ran this point again
        if key in task:
            row[key] = task[key]
    began = time.perf_counter()
    try:
        # UVG's step is a start and the optimality check's reference (line 10);
        # neighbouring solutions are starts only (line 12); the cheapest is kept
        topt = ToptSettings(speed=speed, passes=settings.topt_passes,
                            max_iter=settings.topt_max_iter,
                            schedule_search=settings.topt_schedule_search,
                            clearance=settings.clearance_m, objective=objective)
        sol = solve_best(model, topt, others, uvg, solve_from_uvg=check is None)
    except UvgError as err:
        return {**row, "status": "topt_error", "detail": str(err),
                "solve_s": time.perf_counter() - began}
    row["solve_s"] = time.perf_counter() - began
    summary = sol.summary()
    row.update({"cost": sol.cost, "cost_uvg": sol.cost_uvg, "step_period_s": sol.period,
                "cot_topt": sol.cot_open_loop, "cot_net_topt": sol.cot_net_open_loop,
                # the optimality check's other side (UVG's step in this problem)
                **{k: summary.get(k) for k in ("cot_uvg_step", "uvg_step_feasible",
                                               "worst_violation")},
                "min_clearance_topt_m": summary.get("min_clearance_m"),
                "energy_audit_residual": sol.energy_audit.get("residual_rel"),
                "topt_status": sol.status, "starts": len(sol.starts)})
    if not sol.success:
        return {**row, "status": "topt_failed",
                "detail": f"{status_words(sol.status)} (N={sol.N})"}
    row["solution"] = to_json(sol)
    # the sweep's NMPC; the other variant walks the plan too for the record, and stands
    # in where the sweep's does not walk it cleanly (a fall, a fallback, off speed)
    weight = settings.nmpc_economic_weight
    chosen = _nmpc_walk(model, sol, settings, weight)
    other = None
    if settings.nmpc_compare or not _clean(chosen):
        other = _nmpc_walk(model, sol, settings,
                           0.0 if weight > 0 else COMPARED_ECONOMIC_WEIGHT)
        chosen, other = stand_in(chosen, other)
    row.update(chosen)
    if other is not None:
        row["nmpc_other"] = {k: other.get(k) for k in OTHER_KEYS}
    return row


def _clean(walked: dict) -> bool:
    return walked["status"] == "ok" and walked["fallbacks"] == 0


def stand_in(chosen: dict, other: dict) -> tuple[dict, dict]:
    """(the NMPC walk a row reports, the one it records beside): the sweep's variant
    unless it did not walk the plan cleanly (a fall, a fallback, off speed) and the
    other did."""
    if _clean(other) and not _clean(chosen):
        return other, chosen
    return chosen, other


#: NMPC figures kept of the variant a point walks for comparison (``nmpc_compare``).
OTHER_KEYS = ("nmpc_economic_weight", "status", "detail", "cot_nmpc", "cot_net_nmpc",
              "speed_nmpc_mps", "fallbacks", "min_clearance_m", "update_ms")
#: The economic weight of the comparison walk when the sweep's NMPC tracks only.
COMPARED_ECONOMIC_WEIGHT = 3.0


def _nmpc_walk(model: BipedModel, sol, settings: BenchmarkSettings,
               economic_weight: float) -> dict:
    """NMPC (``economic_weight`` on its stage cost's absolute motor work; 0: tracking
    only) on the plan ``sol``: the row's NMPC figures over the measured window, its
    status "off_speed" when it walked too far from the plan's speed."""
    controller = NmpcController(model, sol, NmpcSettings(
        economic_weight=economic_weight, r=settings.nmpc_torque_weight))
    rep = walk_nmpc(model, controller, settings.settle_steps + settings.steps)
    assert rep.trajectory is not None  # walk_nmpc's report keeps its trajectory
    metrics = window_metrics(model, rep.trajectory, settings)
    nmpc = controller.summary()
    # the speed and period asked of TOPT stay the row's; NMPC's walked ones beside them
    out = {"speed_nmpc_mps": metrics.pop("speed_mps", None),
           "step_period_nmpc_s": metrics.pop("step_period_s", None),
           "cot_nmpc": metrics.pop("cot", None), "cot_net_nmpc": metrics.pop("cot_net", None),
           **metrics, "nmpc_economic_weight": economic_weight,
           "update_ms": 1e3 * nmpc["solve_time_median_s"],
           "update_p99_ms": 1e3 * nmpc["solve_time_p99_s"], "fallbacks": nmpc["fallbacks"]}
    walked_speed, speed = out["speed_nmpc_mps"], sol.speed
    if out["status"] == "ok" and abs(walked_speed - speed) > \
            settings.nmpc_speed_tolerance * speed:
        out["status"] = "off_speed"
        out["detail"] = (f"NMPC walked {walked_speed:.3f} m/s, "
                         f"{100 * (walked_speed / speed - 1):+.0f} % from its reference")
    return out


def with_settings(settings: BenchmarkSettings, **changes) -> dict:
    """Settings data for a worker (plain dict), optionally changed."""
    return replace(settings, **changes).to_dict()
