"""Design search: named design parameters within bounds, the stable passive range's
width maximised subject to goals (speed and step period at a*, the UVG closed loop's
damping, torque limits) as penalties.

The space file (YAML, ``config/design_space.yaml``)::

    parameters:            # dotted names into the parameter file -> [low, high]
      femur.mass: [1.0, 3.0]
      foot.radius: [0.1, 0.4]    # derived: the foot rebuilt as an arc (below)
    goals: {a_star_deg: -0.6, speed_mps: 0.30, speed_tolerance: 0.10, ...}
    evaluation: {scan_from_deg: -0.1, scan_to_deg: -2.0, scan_step_deg: 0.1, ...}
    search: {popsize: 5, maxiter: 8, seed: 1}

A name is a number in the parameter file's structure (``params.to_dict``: ``hip_mass``,
``femur.com``, ``kneecap.damping``, ``torso.inertia`` ...) or one of the derived foot
parameters ``foot.radius`` and ``foot.offset`` (the arc's centre ahead of the tibia axis):
with either, or with ``tibia.length``, the foot becomes an arc of that radius through
the start foot's angular span with its lowest point where the start foot's was relative
to the tibia's end (the start foot's points are fitted by a circle for the defaults).

Each candidate (``Objective.evaluate``, run on a worker): the passive gait at a*
(Newton from the start design's gait, else the heuristics), its speed, period and the
UVG torques along it; the torso design and the UVG closed loop's eigenvalues on level
ground (``gait.walk.uvg_limit_cycle``); the stable range around a* (``passive.scan``,
stopping at the first unstable gait each way). ``score`` turns that into one number to
minimise: minus the width (deg), plus one deg per tolerance by which each goal is
missed (speed, period, closed-loop |eig|, torque), plus the range's distance from
a*; a design without a stable gait at a* scores above every one with it.

Optimiser: SciPy's differential evolution (``scipy.optimize.differential_evolution``):
maintained, already a dependency, derivative-free (the score has kinks where the
stability or the gait's contact sequence changes), bounds native, deterministic for a
seed, the start design put in its first population (``x0``), and its ``workers=``
accepts any map-like callable, which is how candidates reach Dask (``DaskMap``; the
deferred update evaluates a whole generation at once). CMA-ES would need a new package.

Resumable: every evaluated candidate is appended to a JSON-lines file keyed by its
parameter vector, the start design's fingerprint and the goals/evaluation settings;
with ``resume`` the same seeded search replays the cached candidates without
evaluating them. The best design so far is written as it goes.

Compiled code: the generated C bakes the parameters in (``model.codegen``), so each
candidate compiles its own libraries; they go to a scratch directory under the cache
that is removed after the candidate (``_scratch_cache``), so a search does not fill the
cache with one-use libraries.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import yaml

from uvg_ros import progress
from uvg_ros.control.uvg import UvgLaw
from uvg_ros.errors import UvgError
from uvg_ros.gait.passive import find_passive_gait, passive_model, scan
from uvg_ros.gait.poincare import Gait, GaitNotFound, find_gait, passive_step
from uvg_ros.gait.torso import TorsoCannotBalance
from uvg_ros.gait.walk import uvg_limit_cycle, uvg_setup, walk
from uvg_ros.model import params as params_mod
from uvg_ros.model.cache import cache_dir
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import fingerprint_sha256, model_fingerprint

#: Bumped when what a cached evaluation means changes.
CACHE_VERSION = 1
DERIVED = ("foot.radius", "foot.offset", "scale")
#: Scores of designs that fail before a range can be measured (above any real score).
NO_GAIT_SCORE, BAD_PARAMS_SCORE = 100.0, 200.0
UNSTABLE_BASE = 20.0
#: Goals that may be null (not a goal of this search).
OPTIONAL_GOALS = ("speed_mps", "step_period_s", "closed_loop_eig_max", "torque_max_nm")


@dataclass(frozen=True)
class Goals:
    """What the design should do at ``a_star_deg`` (tolerances relative)."""

    a_star_deg: float = -0.6
    speed_mps: float | None = 0.30
    speed_tolerance: float = 0.10
    step_period_s: float | None = 0.67
    period_tolerance: float = 0.15
    closed_loop_eig_max: float | None = 0.95
    torque_max_nm: float | None = 5.0
    range_min_deg: float = 0.6
    #: deg: a* at least this far inside the stable range (a gait near an end where it
    #: vanishes is fragile: the UVG walk's start transient can scuff)
    a_star_margin_deg: float = 0.0


@dataclass(frozen=True)
class Evaluation:
    """How a candidate is measured: the scan window (deg) and step, the resolution of
    its ends, whether the UVG closed loop is computed (needs a torso)."""

    scan_from_deg: float = -0.1
    scan_to_deg: float = -2.0
    scan_step_deg: float = 0.1
    resolution_deg: float = 0.02
    closed_loop: bool = True
    #: a UVG walk of this many steps on level ground from the passive start (torso at
    #: rest at its equilibrium) must complete; 0: no walk
    walk_steps: int = 0


@dataclass(frozen=True)
class SearchSettings:
    popsize: int = 5
    maxiter: int = 8
    seed: int = 1
    mutation: tuple = (0.5, 1.0)
    recombination: float = 0.7


@dataclass(frozen=True)
class Space:
    names: tuple
    lower: tuple
    upper: tuple
    goals: Goals = field(default_factory=Goals)
    evaluation: Evaluation = field(default_factory=Evaluation)
    search: SearchSettings = field(default_factory=SearchSettings)

    @property
    def bounds(self) -> list:
        return list(zip(self.lower, self.upper, strict=True))


# ------------------------------------------------------------------- the space file
def _section(data, key, cls, path):
    raw = data.get(key) or {}
    if not isinstance(raw, dict):
        raise UvgError(f"{path}: {key} must be a mapping")
    known = set(cls.__dataclass_fields__)
    unknown = sorted(set(raw) - known)
    if unknown:
        raise UvgError(f"{path}: {key}.{unknown[0]} is not a setting (known: "
                       f"{', '.join(sorted(known))})")
    values = {}
    for name, value in raw.items():
        default = cls.__dataclass_fields__[name].default
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise UvgError(f"{path}: {key}.{name} must be true or false")
        elif isinstance(default, tuple):
            if not (isinstance(value, list) and all(_is_number(v) for v in value)):
                raise UvgError(f"{path}: {key}.{name} must be a list of numbers")
            value = tuple(float(v) for v in value)
        elif value is None:
            if name not in OPTIONAL_GOALS:
                raise UvgError(f"{path}: {key}.{name} must be given a value")
        elif not _is_number(value) or not math.isfinite(float(value)):
            raise UvgError(f"{path}: {key}.{name} must be a finite number (got {value!r})")
        elif isinstance(default, int):
            least = 0 if name in ("maxiter", "seed", "walk_steps") else 1
            if float(value) != int(value) or int(value) < least:
                raise UvgError(f"{path}: {key}.{name} must be an integer >= {least}")
            value = int(value)
        else:
            value = float(value)
        values[name] = value
    return cls(**values)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def load_space(path, start: params_mod.BipedParams) -> Space:
    """Read and check a space file against the start design (every name must exist)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise UvgError(f"{path}: no such space file") from None
    except (OSError, yaml.YAMLError) as err:
        raise UvgError(f"{path}: not a readable YAML space file ({err})") from None
    if not isinstance(data, dict) or not isinstance(data.get("parameters"), dict) \
            or not data["parameters"]:
        raise UvgError(f"{path}: needs 'parameters', a mapping of name: [low, high]")
    unknown = sorted(set(data) - {"parameters", "goals", "evaluation", "search"})
    if unknown:
        raise UvgError(f"{path}: unknown section '{unknown[0]}'")
    base = params_mod.to_dict(start)
    names, lower, upper = [], [], []
    for name, bounds in data["parameters"].items():
        if not (isinstance(bounds, list) and len(bounds) == 2
                and all(_is_number(b) and math.isfinite(b) for b in bounds)
                and bounds[0] < bounds[1]):
            raise UvgError(f"{path}: parameters.{name} must be [low, high] with low < high")
        if name == "scale":
            if bounds[0] <= 0:
                raise UvgError(f"{path}: parameters.scale must be > 0")
        elif name in DERIVED:
            if start.foot.type == "point":
                raise UvgError(f"{path}: {name} needs an arc or points foot (the start "
                               "design has a point foot)")
        elif not _is_number(_get(base, name)):
            raise UvgError(f"{path}: {name} is not a number of the start design "
                           "(dotted names into the parameter file, e.g. femur.mass, or "
                           f"{' / '.join(DERIVED)})")
        names.append(str(name))
        lower.append(float(bounds[0]))
        upper.append(float(bounds[1]))
    space = Space(tuple(names), tuple(lower), tuple(upper),
                  _section(data, "goals", Goals, path),
                  _section(data, "evaluation", Evaluation, path),
                  _section(data, "search", SearchSettings, path))
    if space.goals.a_star_deg >= 0:
        raise UvgError(f"{path}: goals.a_star_deg must be negative (downhill)")
    if space.evaluation.closed_loop and start.torso is None:
        raise UvgError(f"{path}: evaluation.closed_loop needs a design with a torso "
                       "(set it false)")
    return space


def _get(data, dotted):
    node = data
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _set(data, dotted, value):
    *parents, last = dotted.split(".")
    node = data
    for part in parents:
        node = node[part]
    node[last] = value


# ------------------------------------------------------------------- foot geometry
def fit_circle(points) -> tuple[float, float, float]:
    """(cx, cy, r) of the least-squares circle through ``points`` (Kasa's fit)."""
    p = np.asarray(points, float)
    a = np.column_stack([2 * p[:, 0], 2 * p[:, 1], np.ones(len(p))])
    b = (p ** 2).sum(axis=1)
    cx, cy, c = np.linalg.lstsq(a, b, rcond=None)[0]
    return float(cx), float(cy), float(math.sqrt(c + cx * cx + cy * cy))


@dataclass(frozen=True)
class FootArc:
    """The start foot as an arc: centre x (offset), radius, lowest point's height above
    the tibia's end (drop, usually 0) and the normal angles of its points (rad)."""

    offset: float
    radius: float
    drop: float
    angles: tuple

    @staticmethod
    def of(params: params_mod.BipedParams) -> FootArc:
        f = params.foot
        if f.type == "arc":
            lo, hi = (math.radians(a) for a in f.range_deg)
            angles = tuple(np.linspace(lo, hi, 12))
            cx, cy, r = f.center[0], f.center[1], f.radius
        else:
            cx, cy, r = fit_circle(f.points)
            angles = tuple(math.atan2(y - cy, x - cx) for x, y in f.points)
        return FootArc(cx, r, (cy - r) + params.tibia.length, angles)

    def points(self, offset, radius, tibia_length) -> list:
        cy = -tibia_length + self.drop + radius
        return [[round(offset + radius * math.cos(a), 9), round(cy + radius * math.sin(a), 9)]
                for a in self.angles]


def apply(start: params_mod.BipedParams, names, x, name_suffix="candidate") -> \
        params_mod.BipedParams:
    """The start design with the named parameters set to ``x`` (validated: raises
    ParameterError for a value the parameter file would refuse); ``scale`` first
    (``scaled``), the others set on the scaled design."""
    values = dict(zip(names, (float(v) for v in x), strict=True))
    if "scale" in values:
        start = scaled(start, values.pop("scale"))
    data = copy.deepcopy(params_mod.to_dict(start))
    for name, value in values.items():
        if name not in DERIVED:
            _set(data, name, value)
    if any(n in values for n in (*DERIVED, "tibia.length")) and start.foot.type != "point":
        arc = FootArc.of(start)
        points = arc.points(values.get("foot.offset", arc.offset),
                            values.get("foot.radius", arc.radius), data["tibia"]["length"])
        data["foot"] = {"type": "points", "points": points,
                        "fit_order": start.foot.fit_order if start.foot.type == "points" else 2}
    data["name"] = f"{start.name}_{name_suffix}" if name_suffix else start.name
    return params_mod.from_dict(data, "candidate design")


def vector_of(start: params_mod.BipedParams, names) -> list:
    """The start design's values of the named parameters."""
    data = params_mod.to_dict(start)
    arc = FootArc.of(start) if any(n in DERIVED for n in names) else None
    out = []
    for name in names:
        if name == "scale":
            out.append(1.0)
        elif name == "foot.radius":
            out.append(arc.radius)  # type: ignore[union-attr]
        elif name == "foot.offset":
            out.append(arc.offset)  # type: ignore[union-attr]
        else:
            out.append(float(_get(data, name)))
    return out


def scaled(params: params_mod.BipedParams, s: float) -> params_mod.BipedParams:
    """The design scaled geometrically by ``s`` with its masses kept: lengths x s,
    inertias x s^2, kneecap stiffness and spring x s and damping x s^1.5 (torques scale
    with m g L, time with sqrt(s)). Its passive gaits are the original's in
    dimensionless form: the same angles, slopes and eigenvalues, periods x sqrt(s),
    speeds x sqrt(s) (``test_design_search.py`` checks it on the compass gait)."""
    d = copy.deepcopy(params_mod.to_dict(params))

    def pts(points):
        return [[s * float(a) for a in p] for p in points]

    for key in ("femur", "tibia", "torso"):
        if key in d:
            d[key].update(com=s * d[key]["com"], length=s * d[key]["length"],
                          inertia=s * s * d[key]["inertia"])
    knee = d["knee"]
    for key in ("femur_points", "tibia_points"):
        if key in knee:
            knee[key] = pts(knee[key])
    cap = d["kneecap"]
    cap.update(stiffness=s * cap["stiffness"], spring=s * cap["spring"],
               damping=s ** 1.5 * cap["damping"])
    foot = d["foot"]
    if foot["type"] == "points":
        foot["points"] = pts(foot["points"])
    elif foot["type"] == "arc":
        foot.update(center=[s * v for v in foot["center"]], radius=s * foot["radius"])
    else:
        foot["position"] = [s * v for v in foot["position"]]
    return params_mod.from_dict(d, f"the design scaled by {s:g}")


def scaled_state(z, n_angles: int, s: float) -> list:
    """A section state of the design mapped onto the design scaled by ``s``: the same
    angles, rates / sqrt(s)."""
    z = np.asarray(z, float)
    return [*z[:n_angles], *(z[n_angles:] / math.sqrt(s))]


# ------------------------------------------------------------------- one candidate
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
    gait: Gait | None = None
    if guess is not None:
        try:
            gait = find_gait(reference, a_star, np.asarray(guess, float))
        except GaitNotFound:
            gait = None
    if gait is None:
        try:
            gait = find_passive_gait(reference, a_star, seeds=seeds)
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
    if evaluation.closed_loop or evaluation.walk_steps:
        active = BipedModel(params)
        try:
            setup = uvg_setup(active, gait)
        except TorsoCannotBalance as err:
            out["failure"] = f"torso: {err}"
            return out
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


def _vector_key(x) -> list:
    return [float(v).hex() for v in x]


# ------------------------------------------------------------------- the search
class StopSearch(Exception):
    """The time limit was reached (the best design so far is kept)."""


class EvaluationCache:
    """Evaluated candidates in a JSON-lines file, keyed by the vector and a context
    (start design fingerprint, names, goals, evaluation settings, CACHE_VERSION)."""

    def __init__(self, path: Path, context: dict, resume: bool):
        self.path = Path(path)
        self.context = hashlib.sha256(json.dumps(context, sort_keys=True).encode()).hexdigest()
        self.entries: dict[str, dict] = {}
        if resume and self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    row = json.loads(line)
                except ValueError:
                    continue  # a line cut short by a kill
                if isinstance(row, dict) and row.get("context") == self.context:
                    self.entries[row["key"]] = row
        elif not resume:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.write_text("")

    def key(self, x) -> str:
        text = json.dumps({"context": self.context, "x": _vector_key(x)})
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def get(self, x) -> dict | None:
        row = self.entries.get(self.key(x))
        return None if row is None else row["result"]

    def put(self, x, result: dict):
        key = self.key(x)
        row = {"key": key, "context": self.context, "x": [float(v) for v in x],
               "result": result}
        self.entries[key] = row
        with self.path.open("a") as out:
            out.write(json.dumps(row, allow_nan=False, default=_json_default) + "\n")


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"not JSON: {type(value).__name__}")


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
                write_design(output, params, _header(start_path, space, best, "best so far"))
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


def _header(start_path, space, best, what) -> str:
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
