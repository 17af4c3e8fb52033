"""One candidate's evaluation: what the design does (``measure``), the number the search
minimises (``score``), and the picklable ``Objective`` that runs on a Dask worker.

Each candidate: the passive gait at a* (Newton from the start design's gait, else the
heuristics), its speed, period and the UVG torques along it; the torso design and the
UVG closed loop's eigenvalues on level ground (``gait.walk.uvg_limit_cycle``); the
stable range around a* (``slope_scan.scan``, stopping at the first unstable gait each way).
``score`` turns that into one number to minimise: minus the width (deg), plus one deg
per tolerance by which each goal is missed (speed, period, closed-loop |eig|, torque),
plus the range's distance from a*; a design without a stable gait at a* scores above
every one with it.

Compiled code: the generated C bakes the parameters in (``model.codegen``), so each
candidate compiles its own libraries; they go to a scratch directory under the cache
that is removed after the candidate (``_scratch_cache``), so a search does not fill the
cache with one-use libraries.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from uvg_ros import progress
from uvg_ros.control.uvg import UvgLaw
from uvg_ros.design.candidate import apply, scaled_state
from uvg_ros.design.space import Evaluation, Goals
from uvg_ros.errors import UvgError
from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.poincare import Gait, GaitNotFound, find_gait, passive_step
from uvg_ros.gait.slope_scan import scan
from uvg_ros.gait.torso import TorsoCannotBalance
from uvg_ros.gait.walk import uvg_limit_cycle, uvg_setup, walk
from uvg_ros.model import params as params_mod
from uvg_ros.model.cache import cache_dir
from uvg_ros.model.equations import BipedModel

#: Scores of designs that fail before a range can be measured (above any real score).
NO_GAIT_SCORE, BAD_PARAMS_SCORE = 100.0, 200.0
UNSTABLE_BASE = 20.0


@contextmanager
def _scratch_cache():
    """Compiled libraries of one candidate go to a directory removed afterwards."""
    base = cache_dir()
    base.mkdir(parents=True, exist_ok=True)
    scratch = tempfile.mkdtemp(prefix="design-candidate-", dir=base)
    old = os.environ.get("UVG_ROS_CACHE")
    os.environ["UVG_ROS_CACHE"] = scratch
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("UVG_ROS_CACHE", None)
        else:
            os.environ["UVG_ROS_CACHE"] = old
        shutil.rmtree(scratch, ignore_errors=True)


@contextmanager
def _quiet():
    """No progress lines from inside a candidate (workers would interleave them)."""
    before = dict(progress._settings)
    progress.configure(quiet=True, stream=before["stream"])
    try:
        yield
    finally:
        progress.configure(**before)


def search_grid(evaluation: Evaluation, a_star_deg: float) -> list:
    """The scan grid (rad): a* and its multiples of the step within the window."""
    lo = min(evaluation.scan_from_deg, evaluation.scan_to_deg)
    hi = max(evaluation.scan_from_deg, evaluation.scan_to_deg)
    step = abs(evaluation.scan_step_deg)
    down = int(math.floor((a_star_deg - lo) / step + 1e-9))
    up = int(math.floor((hi - a_star_deg) / step + 1e-9))
    return [math.radians(a_star_deg + k * step) for k in range(up, -down - 1, -1)]


def measure(params: params_mod.BipedParams, goals: Goals, evaluation: Evaluation,
            guess=None, seeds: bool = False, follow_unstable: bool = False) -> dict:
    """What a design does, as plain data: the passive gait at a* (speed, period, |eig|),
    the UVG torques along it, the torso and closed loop (if ``evaluation.closed_loop``)
    and the stable range around a* (``range_deg`` None when a*'s gait is unstable).
    ``failure`` names the first thing that failed (the rest is then absent)."""
    out: dict = {"failure": None}
    reference = passive_model(params)
    a_star = math.radians(goals.a_star_deg)
    try:
        gait = _gait_at(reference, a_star, guess, seeds)
    except GaitNotFound as err:
        out["failure"] = f"no passive gait at a*: {err}"
        return out
    eig = float(np.max(np.abs(gait.eigenvalues)))
    out.update(speed_mps=gait.speed, step_period_s=gait.step_period,
               step_length_m=gait.step_length, passive_eig_max=eig, stable=gait.stable,
               state=[float(v) for v in gait.z])
    law = UvgLaw(gait.model, gait.slope)
    traj = passive_step(gait)
    tau = np.array([law.torques(q, int(st)) for q, st in zip(traj.q, traj.stance,
                                                               strict=True)])
    out["torque_max_nm"] = float(np.max(np.abs(tau)))
    if (evaluation.closed_loop or evaluation.walk_steps) \
            and not _measure_uvg(params, gait, evaluation, out):
        return out
    if not gait.stable:
        out["range_deg"] = None
        return out
    result = scan(reference, search_grid(evaluation, goals.a_star_deg), guess=gait.z,
                  start=a_star, start_attempts=1, resolution_deg=evaluation.resolution_deg,
                  seeds=seeds, follow_unstable=follow_unstable)
    window = result.stable_range()
    out["range_deg"] = None if window is None else [math.degrees(s) for s in window]
    out["edges"] = [e.summary() for e in result.edges]
    return out


def _gait_at(reference: BipedModel, a_star: float, guess, seeds: bool) -> Gait:
    """The passive gait at a*: Newton from ``guess`` if it converges, else the search."""
    if guess is not None:
        try:
            return find_gait(reference, a_star, np.asarray(guess, float))
        except GaitNotFound:
            pass
    return find_passive_gait(reference, a_star, seeds=seeds)


def _measure_uvg(params: params_mod.BipedParams, gait: Gait, evaluation: Evaluation,
                 out: dict) -> bool:
    """The active design under UVG from ``gait`` into ``out``: the torso's equilibrium,
    the walk (``evaluation.walk_steps``), the closed loop's eigenvalues; False when the
    torso cannot balance (``out["failure"]`` says so)."""
    active = BipedModel(params)
    try:
        setup = uvg_setup(active, gait)
    except TorsoCannotBalance as err:
        out["failure"] = f"torso: {err}"
        return False
    if setup.torso is not None:
        out["torso_theta_deg"] = math.degrees(setup.torso.theta_stable)
        out["u_c_mean_nm"] = setup.torso.u_c_mean
    if evaluation.walk_steps:
        traj = walk(active, setup.controller(), setup.initial, evaluation.walk_steps)
        out["walk_steps_completed"] = traj.steps_completed
        out["walk_failure"] = traj.failure.kind if traj.failure else None
    if evaluation.closed_loop:
        try:
            cycle = uvg_limit_cycle(active, setup)
            moduli = sorted((float(abs(e)) for e in cycle.eigenvalues), reverse=True)
            out["closed_loop_eigenvalues_abs"] = moduli
            out["closed_loop_eig_max"] = moduli[0]
        except GaitNotFound as err:
            out["closed_loop_failure"] = str(err)
    return True


def score(result: dict, goals: Goals) -> float:
    """The number the search minimises (see the module's docstring)."""
    if (result.get("failure") or "").startswith("parameters"):
        return BAD_PARAMS_SCORE
    if "speed_mps" not in result:
        return NO_GAIT_SCORE
    penalty = goal_penalty(result, goals)
    if result.get("failure"):  # the torso cannot balance
        return UNSTABLE_BASE + penalty + 5.0
    window = result.get("range_deg")
    if not window:
        return UNSTABLE_BASE + penalty + min(result["passive_eig_max"], 10.0)
    lo, hi = window
    outside = max(0.0, lo - goals.a_star_deg, goals.a_star_deg - hi)
    return -(hi - lo) + penalty + 10.0 * outside


def goal_misses(result: dict, goals: Goals) -> dict:
    """How many tolerances each goal is missed by (0: met)."""
    misses = {}
    if goals.speed_mps is not None and "speed_mps" in result:
        rel = abs(result["speed_mps"] / goals.speed_mps - 1)
        misses["speed"] = max(0.0, rel - goals.speed_tolerance) / goals.speed_tolerance
    if goals.step_period_s is not None and "step_period_s" in result:
        rel = abs(result["step_period_s"] / goals.step_period_s - 1)
        misses["period"] = max(0.0, rel - goals.period_tolerance) / goals.period_tolerance
    if goals.closed_loop_eig_max is not None and "closed_loop_eig_max" in result:
        # one tolerance = 0.05 of modulus
        misses["closed_loop"] = max(0.0, result["closed_loop_eig_max"]
                                    - goals.closed_loop_eig_max) / 0.05
    elif goals.closed_loop_eig_max is not None and "closed_loop_failure" in result:
        misses["closed_loop"] = 10.0
    if goals.torque_max_nm is not None and "torque_max_nm" in result:
        misses["torque"] = max(0.0, result["torque_max_nm"] / goals.torque_max_nm - 1) / 0.1
    if result.get("walk_failure"):
        # ten tolerances for a walk that fails at once, fewer the later it fails
        done = result.get("walk_steps_completed", 0)
        misses["walk"] = 10.0 / (1 + done)
    window = result.get("range_deg")
    if window:
        misses["range"] = max(0.0, goals.range_min_deg - (window[1] - window[0])) / 0.1
        if goals.a_star_margin_deg > 0:
            inside = min(goals.a_star_deg - window[0], window[1] - goals.a_star_deg)
            # one tolerance per 0.05 deg short of the margin
            misses["margin"] = max(0.0, goals.a_star_margin_deg - inside) / 0.05
    return misses


def goal_penalty(result: dict, goals: Goals) -> float:
    m = goal_misses(result, goals)
    return sum(v for k, v in m.items() if k != "range")


@dataclass
class Objective:
    """A candidate's evaluation, picklable for Dask workers: the start design (plain
    data), the names, the goals and evaluation settings, the start gait as a guess."""

    start: dict
    names: tuple
    goals: Goals
    evaluation: Evaluation
    guess: list | None = None

    def evaluate(self, x) -> dict:
        """Measure the candidate ``x`` (``measure``) in a scratch compile cache; never
        raises for a design that does not walk (``failure`` says why)."""
        t0 = time.monotonic()
        start = params_mod.from_dict(self.start, "start design")
        try:
            params = apply(start, self.names, x)
        except UvgError as err:
            return {"failure": f"parameters: {err}", "seconds": time.monotonic() - t0}
        guess = self.guess
        if guess is not None and "scale" in self.names:
            guess = scaled_state(guess, len(guess) // 2,
                                 float(x[list(self.names).index("scale")]))
        with _scratch_cache(), _quiet():
            try:
                out = measure(params, self.goals, self.evaluation, guess)
            except (UvgError, np.linalg.LinAlgError, ValueError, FloatingPointError) as err:
                out = {"failure": f"error: {type(err).__name__}: {err}"}
        out["seconds"] = time.monotonic() - t0
        return out

    def __call__(self, x) -> float:
        return score(self.evaluate(x), self.goals)
