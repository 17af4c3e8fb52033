"""The search driver: differential evolution over a space (serial, or candidates on
Dask through ``DaskMap``), the cache replayed on resume, the best design written as it
goes, and the best design re-verified from scratch (``verify``)."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import yaml

from uvg_ros import progress
from uvg_ros.design.candidate import apply, vector_of
from uvg_ros.design.evaluation import Objective, goal_misses, measure, score
from uvg_ros.design.resume import CACHE_VERSION, EvaluationCache
from uvg_ros.design.space import Evaluation, Goals, Space
from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.poincare import GaitNotFound
from uvg_ros.model import params as params_mod
from uvg_ros.model.fingerprint import fingerprint_sha256, model_fingerprint


class StopSearch(Exception):
    """The time limit was reached (the best design so far is kept)."""


class CandidateMap:
    """The map-like callable handed to differential evolution as ``workers``: cached
    candidates from the cache, the others through ``submit_all`` (serial: in this
    process; Dask: ``DaskMap``), each result stored, the best written as it comes."""

    def __init__(self, objective: Objective, cache: EvaluationCache,
                 run_all: Callable, on_result: Callable, deadline: float | None):
        self.objective, self.cache, self.run_all = objective, cache, run_all
        self.on_result, self.deadline = on_result, deadline
        self.evaluated = self.replayed = 0

    def __call__(self, func, iterable):
        xs = [np.asarray(x, float) for x in iterable]
        results: list = [None] * len(xs)
        todo = []
        for i, x in enumerate(xs):
            cached = self.cache.get(x)
            if cached is None:
                todo.append(i)
            else:
                results[i] = cached
                self.replayed += 1
                self.on_result(x, cached, True)
        if todo and self.deadline is not None and time.monotonic() > self.deadline:
            raise StopSearch

        def done(i, result):
            results[i] = result
            self.cache.put(xs[i], result)
            self.evaluated += 1
            self.on_result(xs[i], result, False)

        self.run_all(self.objective.evaluate, [(i, xs[i]) for i in todo], done,
                     self.deadline)
        return [score(r, self.objective.goals) for r in results]


def run_serial(evaluate, items, done, deadline):
    for i, x in items:
        if deadline is not None and time.monotonic() > deadline:
            raise StopSearch
        done(i, evaluate(x))


class DaskMap:
    """Candidates on a Dask cluster: ``client.submit`` each, results as they complete
    (so the cache and the best design grow meanwhile)."""

    def __init__(self, client):
        self.client = client

    def __call__(self, evaluate, items, done, deadline):
        from distributed import as_completed

        futures = {}
        for i, x in items:
            futures[self.client.submit(evaluate, x, pure=False)] = i
        try:
            for future in as_completed(list(futures)):
                done(futures[future], future.result())
                if deadline is not None and time.monotonic() > deadline:
                    raise StopSearch
        finally:
            self.client.cancel([f for f in futures if not f.done()])


@dataclass
class SearchResult:
    best_x: list
    best_result: dict
    best_score: float
    evaluations: int
    replayed: int
    wall_s: float
    stopped: bool
    named: dict = field(default_factory=dict)


def write_design(path: Path, params: params_mod.BipedParams, header: str):
    """The design as a parameter file with a comment header (atomic)."""
    path = Path(path)
    text = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    text += yaml.safe_dump(params_mod.to_dict(params), sort_keys=False,
                           default_flow_style=None, width=100)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def search(start_path, space: Space, output, run_all=None, resume: bool = False,
           time_limit_s: float | None = None, cache_path=None) -> SearchResult:
    """Differential evolution over ``space`` from the design in ``start_path``; writes
    the best design so far to ``output``; ``run_all``: ``run_serial`` (default) or a
    ``DaskMap``. Returns the best candidate (not yet re-verified: ``verify``)."""
    from scipy.optimize import differential_evolution

    start = params_mod.load(start_path)
    output = Path(output)
    cache_path = Path(cache_path) if cache_path else output.with_suffix(".evals.jsonl")
    goals, evaluation = space.goals, space.evaluation
    try:
        with progress.activity("design search: the start design's gait"):
            start_gait = find_passive_gait(passive_model(start),
                                           math.radians(goals.a_star_deg))
        guess = [float(v) for v in start_gait.z]
    except GaitNotFound:
        guess = None
    context = {"start": fingerprint_sha256(model_fingerprint(start)), "names": space.names,
               "bounds": space.bounds, "goals": asdict(goals),
               "evaluation": asdict(evaluation), "version": CACHE_VERSION}
    cache = EvaluationCache(cache_path, context, resume)
    objective = Objective(params_mod.to_dict(start), space.names, goals, evaluation, guess)
    s = space.search
    dim = len(space.names)
    total = max(5, s.popsize * dim) * (s.maxiter + 1)  # scipy's population: >= 5
    best: dict = {"score": math.inf, "x": None, "result": None}
    t0 = time.monotonic()
    deadline = None if time_limit_s is None else t0 + time_limit_s
    with progress.bar("design search", total=total, unit="candidates") as shown:

        def on_result(x, result, replayed):
            value = score(result, goals)
            if value < best["score"]:
                best.update(score=value, x=[float(v) for v in x], result=result)
                params = apply(start, space.names, x)
                write_design(output, params, header(start_path, space, best, "best so far"))
            window = best["result"].get("range_deg") if best["result"] else None
            width = f"{window[1] - window[0]:.3f} deg" if window else "none"
            shown.advance(detail=f"best score {best['score']:.3f} (stable width {width})"
                                 + (" [cached]" if replayed else ""))

        mapper = CandidateMap(objective, cache, run_all or run_serial, on_result, deadline)
        # inside the bounds by a hair: scipy rescales x0 and refuses 1 + 2e-16
        lo, hi = np.array(space.lower), np.array(space.upper)
        margin = 1e-9 * (hi - lo)
        x0 = np.clip(vector_of(start, space.names), lo + margin, hi - margin)
        stopped = False
        try:
            differential_evolution(objective, space.bounds, popsize=s.popsize,
                                   maxiter=s.maxiter, seed=s.seed, mutation=s.mutation,
                                   recombination=s.recombination, x0=x0,
                                   init="latinhypercube", polish=False,
                                   updating="deferred", workers=mapper, tol=0.0)
        except StopSearch:
            stopped = True
    named = dict(zip(space.names, best["x"] or [], strict=False))
    return SearchResult(best["x"], best["result"], best["score"], mapper.evaluated,
                        mapper.replayed, time.monotonic() - t0, stopped, named)


def header(start_path, space, best, what) -> str:
    r = best["result"] or {}
    window = r.get("range_deg")
    lines = [f"Design search result ({what}) from {start_path} (uvg-ros design).",
             "Searched: " + ", ".join(f"{n} = {v:.6g}" for n, v in
                                      zip(space.names, best["x"] or [], strict=False)),
             f"Score {best['score']:.4f}; at a* = {space.goals.a_star_deg:g} deg: speed "
             f"{r.get('speed_mps', math.nan):.4f} m/s, period "
             f"{r.get('step_period_s', math.nan):.4f} s, passive max|eig| "
             f"{r.get('passive_eig_max', math.nan):.4f}, closed-loop max|eig| "
             f"{r.get('closed_loop_eig_max', math.nan):.4f}",
             "Stable range (search resolution): " + (
                 f"{window[0]:.3f} .. {window[1]:.3f} deg" if window else "none")]
    return "\n".join(lines)


def verify(params: params_mod.BipedParams, goals: Goals, evaluation: Evaluation,
           resolution_deg: float = 0.01, step_deg: float = 0.05) -> dict:
    """The design measured from scratch: no seeds, no guess (the heuristics find the
    gait), the scan at ``step_deg`` with its ends to ``resolution_deg``, following
    unstable gaits too; plus the goals' misses."""
    fine = Evaluation(evaluation.scan_from_deg, evaluation.scan_to_deg, step_deg,
                      resolution_deg, evaluation.closed_loop)
    with progress.activity("design search: re-verifying the best design"):
        out = measure(params, goals, fine, guess=None, seeds=False, follow_unstable=True)
    out["goal_misses"] = goal_misses(out, goals)
    out["goals_met"] = out.get("failure") is None and bool(out.get("range_deg")) and all(
        v == 0 for v in out["goal_misses"].values()) and _contains(out, goals)
    return out


def _contains(out, goals) -> bool:
    window = out.get("range_deg")
    return bool(window) and window[0] <= goals.a_star_deg <= window[1]
