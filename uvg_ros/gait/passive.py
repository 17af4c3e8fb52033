"""Passive gaits without a hand-made guess, and their continuation over slopes.

``find_passive_gait(model, slope)`` needs no initial state. ``candidate_states`` makes
heuristic Poincare-section states (just after heelstrike, leg 1 in stance) by staging a
heelstrike: straight legs about +-alpha with the swing foot on the ground, stance rate
-v/L, swing rate a fraction of it, then the model's own impact and relabelling, so
every candidate is a consistent post-impact state. The speed v is either taken from a
grid or chosen so that the impact loses what the slope gives over the step
(``energy_balanced_speed``). Each candidate settles for a few passive steps
(``gait.settle``); Newton (``gait.find_gait``) starts from the ones that survive.

Seeds (``seeds=True``, the default) only shorten the search and never replace it:
gaits found before (a per-design cache, ``seed_file``) and, for the compass gait, the
literature's fixed point. Newton re-verifies every seed; with ``seeds=False`` the
search runs from the heuristics alone (the tests check it still finds the gaits).
``scan`` continues a gait found at one slope to its neighbours in both directions and
reports the stable range. Slopes are in rad here (``a < 0`` is downhill, see
``params.py``); the command line speaks degrees.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from uvg_ros import progress
from uvg_ros.gait.poincare import Gait, GaitNotFound, find_gait, settle
from uvg_ros.model.cache import CacheTable, cache_dir, cache_key
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.params import BipedParams, KneeParams, to_dict

#: A SEED, not an answer: near the compass gait's fixed point at 3 deg in section
#: coordinates [th1f, th1k, th2f, th2k, rates...], half inter-leg angle 0.27 rad
#: (Goswami et al. 1996). Tried first when seeds are on; the heuristics find the same
#: gait without it (test_gait.py).
COMPASS_SEED = np.array([0.2713, 0.0, -0.2713, 0.0, -1.093, 0.0, -0.376, 0.0])
COMPASS_SEED_SLOPE = 0.0525  # rad

#: Environment variable naming the seed cache file (default: gait_seeds.json in the
#: cache directory, see ``uvg_ros.model.cache.cache_dir``).
SEED_FILE_ENV = "UVG_ROS_GAIT_SEEDS"

#: Heuristic grid, tried in this order (middle values first: most gaits live there):
#: half inter-leg angles at heelstrike (rad), walking speeds (m/s), and the swing
#: femur's rate just before heelstrike as a multiple of the stance leg's (a passive
#: swing leg is usually already swinging back at heelstrike: ratio ~1).
ALPHAS = (0.2, 0.15, 0.27, 0.1)
SPEEDS = (0.6, 0.9, 0.4, 1.2)
SWING_RATIOS = (1.0, 0.5, 0.0)


def passive_model(params: BipedParams) -> BipedModel:
    """The passive reference model: a torso is replaced by its mass at the hip
    (DESIGN.md section 4); a torso-less design is used as it is."""
    return BipedModel(params.passive_reference())


def is_compass_like(model: BipedModel) -> bool:
    """Rigid knees and a point foot: the compass gait's heuristic applies."""
    return model.rigid_knees and model.foot.a0 == 0.0


def section_from_heelstrike(model: BipedModel, alpha: float, speed: float,
                            swing_ratio: float) -> np.ndarray | None:
    """A section state made by a heelstrike: straight legs, stance (leg 1) at -alpha
    rotating forward at speed/L, swing leg (leg 2) turned until its foot touches the
    ground ahead, rotating at swing_ratio times the stance rate; then the impact
    (``model.heelstrike``) and the leg relabelling W. None if no such touchdown."""
    staged = _staged_heelstrike(model, alpha, speed, swing_ratio)
    if staged is None:
        return None
    q, dq = staged
    dq_plus, _ = model.heelstrike(q, dq, 2)
    return model.reduced_from_state(model.W @ q, model.W @ dq_plus)


def _staged_heelstrike(model, alpha, speed, swing_ratio):
    """The full pre-impact state (q, dq) of ``section_from_heelstrike``, or None."""
    n = model.n_angles
    z = np.zeros(2 * n)
    z[0] = -alpha
    z[n] = -speed / model.params.leg_length
    z[n + 2] = swing_ratio * z[n]

    # scipy.optimize here, not at the top: 0.45 s of the controller nodes' start-up,
    # which import this module for passive_model only.
    from scipy.optimize import brentq

    def swing_height(th2f):
        z[2] = th2f
        q, _ = model.state_from_reduced(z, 1)
        return float(model.events[1](q)[0])

    try:
        z[2] = brentq(swing_height, 0.0, 2.0 * alpha + 0.3, xtol=1e-12)
    except ValueError:
        return None
    q, dq = model.state_from_reduced(z, 1)
    if float(model.events[1](q)[1]) <= 0:  # the touchdown must be ahead
        return None
    return q, dq


def rigid_twin(params: BipedParams) -> BipedParams:
    """The same design with its knees locked (compass-gait convention for the swing
    foot): its gait is easy to find and is where a kneed gait usually starts from."""
    return replace(params, knee=KneeParams("rigid"), scuff_check=False)


def energy_balanced_speed(model: BipedModel, alpha: float, swing_ratio: float,
                          slope: float) -> float | None:
    """The speed (m/s) at which the staged heelstrike of ``section_from_heelstrike``
    loses the energy a periodic gait gains over one step, m g sin|a| d (d: the feet's
    distance along the ground). The impact is linear in the velocities, so its
    kinetic-energy loss is the loss at 1 m/s times v^2. None without a touchdown or
    without loss."""
    staged = _staged_heelstrike(model, alpha, 1.0, swing_ratio)
    if staged is None:
        return None
    q, dq = staged
    dq_plus, _ = model.heelstrike(q, dq, 2)
    M = model.mass_matrix(q)
    loss_at_unit_speed = 0.5 * (dq @ M @ dq - dq_plus @ M @ dq_plus)
    distance = float(model.events[1](q)[1])
    p = model.params
    gain = p.total_mass * p.gravity * math.sin(abs(slope)) * distance
    if loss_at_unit_speed <= 0 or gain <= 0:
        return None
    return math.sqrt(gain / loss_at_unit_speed)


def _balanced_states(model, slope):
    for alpha in ALPHAS:
        for ratio in SWING_RATIOS:
            speed = energy_balanced_speed(model, alpha, ratio, slope)
            z = None if speed is None else section_from_heelstrike(model, alpha, speed, ratio)
            if z is not None:
                yield z


def _grid_states(model):
    for alpha in ALPHAS:
        for speed in SPEEDS:
            for ratio in SWING_RATIOS:
                z = section_from_heelstrike(model, alpha, speed, ratio)
                if z is not None:
                    yield z


def seed_states(model: BipedModel, slope: float):
    """Newton starts that are seeds, not heuristics (a generator): the gait stored for
    this design and slope, then for a compass-like model the literature's gait."""
    stored = _seed_cache_get(model, slope)
    if stored is not None:
        yield stored
    if is_compass_like(model):
        # Step angle and rates grow with slope^(1/3) (Garcia et al. 1998's scaling).
        yield COMPASS_SEED * (max(abs(slope), 1e-4) / COMPASS_SEED_SLOPE) ** (1 / 3)


def candidate_states(model: BipedModel, slope: float, seeds: bool = True):
    """Heuristic section states (2 n_angles,), most plausible first (a generator).
    ``seeds`` is passed on to the search for a kneed model's rigid twin."""
    compass = is_compass_like(model)
    if not model.rigid_knees:
        # A kneed walker released from its rigid-knee twin's gait usually settles onto
        # its own gait (the swing knee then flexes and locks again before heelstrike).
        try:
            twin = find_passive_gait(BipedModel(rigid_twin(model.params)), slope,
                                     seeds=seeds)
        except GaitNotFound:
            pass
        else:
            yield twin.z
    # The compass gait's basin is too narrow for the speed grid (none of its speeds
    # settles at 3 deg): energy-balanced speeds first there, after the grid elsewhere.
    if compass:
        yield from _balanced_states(model, slope)
    yield from _grid_states(model)
    if not compass:
        yield from _balanced_states(model, slope)


@dataclass
class Settled:
    """A candidate that survived ``steps`` passive steps."""

    start: np.ndarray
    z: np.ndarray
    change: float  # max |step-to-step change| of the section state over the last step


def settled_states(model: BipedModel, slope: float, steps: int = 4, seeds: bool = True):
    """Candidates that walk ``steps`` passive steps on ``slope`` (rad), in the order of
    ``candidate_states`` (a generator: stop reading when you have enough)."""
    for z0 in candidate_states(model, slope, seeds):
        try:
            z, changes = settle(model, slope, z0, steps=steps)
        except GaitNotFound:
            continue
        yield Settled(z0, z, changes[-1])


def find_passive_gait(model: BipedModel, slope: float, guess=None,
                      attempts: int = 3, seeds: bool = True) -> Gait:
    """Fixed point of the passive step map on ``slope`` (rad).

    With ``guess`` (a section state) Newton starts there; otherwise from each settled
    heuristic state in turn, up to ``attempts`` of them. ``seeds`` (see the module's
    docstring) lets the seed cache and the compass seed go first, and stores the gait
    found as a seed. Raises GaitNotFound."""
    if guess is not None:
        return find_gait(model, slope, np.asarray(guess, float))
    # Newton starts from a seed directly (settling first would walk away from an
    # unstable gait) and re-verifies it; a seed that fails leaves the search to it.
    for seed in seed_states(model, slope) if seeds else ():
        try:
            gait = find_gait(model, slope, seed)
        except GaitNotFound:
            continue
        _seed_cache_put(model, slope, gait.z)
        return gait
    gait = _search(model, slope, attempts, seeds)
    if seeds:
        _seed_cache_put(model, slope, gait.z)
    return gait


def _seed_key(model: BipedModel, slope: float) -> str:
    return cache_key("gait_seeds", to_dict(model.params), round(slope, 12))


def seed_file() -> Path:
    """The seed cache: ``$UVG_ROS_GAIT_SEEDS``, else gait_seeds.json in the cache
    directory (tests point it at a private file)."""
    return Path(os.environ.get(SEED_FILE_ENV) or cache_dir() / "gait_seeds.json")


def _seed_cache_get(model, slope):
    """A fixed point found earlier for this design and slope (only a seed for Newton,
    never a result: the gait is always recomputed from it)."""
    return CacheTable(seed_file()).get(_seed_key(model, slope),
                                       lambda z: _section_state(model, z))


def _section_state(model: BipedModel, values) -> np.ndarray | None:
    z = np.array(values, dtype=float)
    return z if z.shape == (2 * model.n_angles,) and np.all(np.isfinite(z)) else None


def _seed_cache_put(model, slope, z):
    CacheTable(seed_file()).put(_seed_key(model, slope), [float(v) for v in z])


def _search(model, slope, attempts, seeds=True):
    reasons = []
    for settled in settled_states(model, slope, seeds=seeds):
        try:
            return find_gait(model, slope, settled.z)
        except GaitNotFound as err:
            reasons.append(str(err))
        if len(reasons) >= attempts:
            break
    where = f"{math.degrees(slope):.3g} deg"
    if not reasons:
        raise GaitNotFound(f"no heuristic initial state walks passively on {where}")
    raise GaitNotFound(f"Newton failed from {len(reasons)} settled initial states on "
                       f"{where} (first: {reasons[0]})")


# ------------------------------------------------------------------------ slope scans
#: deg: how closely a scan locates each end of the stable range (step halving).
EDGE_RESOLUTION_DEG = 0.01
#: deg: the longest slope step continuation takes (a grid coarser than this is walked
#: in sub-steps; smaller steps keep Newton on the branch it follows).
MAX_STEP_DEG = 0.1

#: How a stable range ends (``Edge.kind``).
WINDOW_END = "window_end"              # still stable at the last slope of the window
PERIOD_DOUBLING = "period_doubling"    # a real eigenvalue leaves through -1
THROUGH_PLUS_ONE = "through_plus_one"  # a real eigenvalue leaves through +1
COMPLEX_PAIR = "complex_pair"          # a complex pair leaves the unit circle
VANISHES = "vanishes"                  # the gait itself is lost (Newton fails)
EDGE_KINDS = (WINDOW_END, PERIOD_DOUBLING, THROUGH_PLUS_ONE, COMPLEX_PAIR, VANISHES)


@dataclass
class ScanPoint:
    slope: float                 # rad
    gait: Gait | None
    reason: str = ""
    failure: str | None = None   # the simulator's failure kind when the gait was lost

    def summary(self) -> dict:
        if self.gait is None:
            return {"slope_deg": math.degrees(self.slope), "found": False,
                    "reason": self.reason}
        s = self.gait.summary()
        keep = ("found", "slope_deg", "step_length_m", "step_period_s", "speed_mps",
                "eigenvalues_abs", "stable")
        return {k: s[k] for k in keep}


@dataclass
class Edge:
    """One end of the stable range: ``stable`` (rad) is the outermost stable gait found,
    ``beyond`` (rad, within the resolution of it) the nearest slope tried outside,
    where the gait is unstable or lost; None at the window's end. ``eigenvalue``: the
    eigenvalue of largest modulus of the gait beyond (of the last stable gait when the
    gait vanishes: near +1 there, the branch folds)."""

    side: str                    # "lower" (more negative slope end) or "upper"
    stable: float
    beyond: float | None
    kind: str
    detail: str = ""
    eigenvalue: complex | None = None
    failure: str | None = None

    def summary(self) -> dict:
        eig = None if self.eigenvalue is None else {
            "re": float(self.eigenvalue.real), "im": float(self.eigenvalue.imag),
            "abs": float(abs(self.eigenvalue))}
        return {"side": self.side, "stable_slope_deg": math.degrees(self.stable),
                "lost_slope_deg": None if self.beyond is None else math.degrees(self.beyond),
                "kind": self.kind, "failure": self.failure, "detail": self.detail,
                "critical_eigenvalue": eig}


@dataclass
class Scan:
    """Gaits over a slope grid (``points``, ordered as given), every gait the
    continuation and the edge refinement found (``branch``, by slope), the stable range
    and how each of its ends loses stability (``edges``, lower then upper)."""

    points: list = field(default_factory=list)
    start: float | None = None   # rad, where the first gait was found
    branch: list = field(default_factory=list)
    edges: list = field(default_factory=list)

    @property
    def found(self) -> bool:
        return any(p.gait is not None for p in self.points + self.branch)

    def stable_range(self) -> tuple[float, float] | None:
        """(lo, hi) slopes (rad, lo < hi) of the stable range found, each end located
        to ``EDGE_RESOLUTION_DEG`` (or the window's end); None if no gait is stable."""
        if not self.edges:
            return None
        return self.edges[0].stable, self.edges[1].stable

    def width(self) -> float:
        """Width (rad) of the stable range, 0 without one."""
        window = self.stable_range()
        return 0.0 if window is None else window[1] - window[0]


def coverage_order(n: int) -> list[int]:
    """Indices 0..n-1 in an order that covers the range evenly early: the middle, then
    the middles of both halves, and so on (the ends last)."""
    order, queue = [], [(0, n - 1)]
    while queue:
        lo, hi = queue.pop(0)
        if lo > hi:
            continue
        mid = (lo + hi) // 2
        order.append(mid)
        queue += [(lo, mid - 1), (mid + 1, hi)]
    return order


def classify_instability(gait: Gait) -> tuple[str, complex]:
    """How the unstable ``gait`` left stability: the kind of its eigenvalue of largest
    modulus (the one that crossed, for a gait just past an edge) and that eigenvalue."""
    eigenvalues = np.asarray(gait.eigenvalues, complex)
    critical = complex(eigenvalues[int(np.argmax(np.abs(eigenvalues)))])
    if abs(critical.imag) > 1e-6 * abs(critical):
        return COMPLEX_PAIR, critical
    return (PERIOD_DOUBLING if critical.real < 0 else THROUGH_PLUS_ONE), critical


_KIND_TEXT = {PERIOD_DOUBLING: "an eigenvalue through -1 (period doubling)",
              THROUGH_PLUS_ONE: "an eigenvalue through +1",
              COMPLEX_PAIR: "a complex pair leaves the unit circle",
              WINDOW_END: "still stable at the window's end"}


def scan(model: BipedModel, slopes, guess=None, start=None,
         start_attempts: int | None = None, resolution_deg: float = EDGE_RESOLUTION_DEG,
         max_step_deg: float = MAX_STEP_DEG, seeds: bool = True,
         follow_unstable: bool = True) -> Scan:
    """Passive gaits over ``slopes`` (rad, ordered) and the stable range among them.

    1. A first gait: at the grid slope nearest ``start`` (else over the whole window,
       middle first, ``coverage_order``), Newton from ``guess`` when given, then from
       the stored seeds at every slope (with ``seeds``), then the heuristics
       (``find_passive_gait``: staged heelstrikes, the rigid-knee twin's gait) slope by
       slope, up to ``start_attempts`` slopes (None: all).
    2. Continuation both ways to the window's ends through every grid slope, in steps
       of at most ``max_step_deg``, each Newton started from the secant through the
       last two gaits (a long step can land Newton on another branch: the compass
       gait's continuation from -1 to -2 deg in one step does); when Newton fails the
       step is halved, down to ``resolution_deg``, before the gait is declared lost
       (with the simulator's failure kind). ``follow_unstable=False`` stops each
       direction at its first unstable gait (enough to bracket the stable range
       around a stable start: a design search's shortcut).
    3. Each end of the stable run (the widest one, if the stability comes and goes)
       is located to ``resolution_deg`` by halving the interval
       between the last stable gait and the first unstable one, and classified
       (``Edge.kind``: an eigenvalue through -1 or +1, a complex pair, the gait
       vanishing, or the window's end)."""
    slopes = [float(s) for s in slopes]
    if not slopes:
        return Scan()
    resolution = math.radians(resolution_deg)
    if start is not None:
        order = sorted(range(len(slopes)), key=lambda i: abs(slopes[i] - start))
    else:
        order = coverage_order(len(slopes))
    tried: dict[int, ScanPoint] = {}   # the first-gait search's failures, by grid index
    found_at: dict[float, ScanPoint] = {}  # every point continuation reached, by slope
    with progress.bar("passive scan", total=len(slopes), unit="slopes") as shown:

        def note(detail: str):
            grid = sum(1 for s in slopes if s in found_at) + len(tried)
            shown.update(min(grid, len(slopes)), detail)

        def record(point: ScanPoint):
            found_at[point.slope] = point
            state = "gait" if point.gait is not None else "no gait"
            note(f"{math.degrees(point.slope):.3f} deg: {state}")

        first = _first_gait(model, slopes, order, guess, start_attempts, seeds, tried, note)
        if first is not None:
            i0, gait0 = first
            record(ScanPoint(slopes[i0], gait0))
            tried.pop(i0, None)
            for direction in (slopes[i0 + 1:], slopes[:i0][::-1]):
                _continue(model, slopes[i0], gait0, direction, resolution,
                          math.radians(max_step_deg), record, follow_unstable)
            for i in list(tried):
                if slopes[i] in found_at:
                    del tried[i]
            edges = _edges(model, found_at, slopes, resolution, record)
        else:
            edges = []
        shown.update(len(slopes))
    branch = [found_at[s] for s in sorted(found_at)]
    points = []
    for i, s in enumerate(slopes):
        if s in found_at:
            points.append(found_at[s])
        elif i in tried:
            points.append(tried[i])
        else:
            lost = [p for p in branch if p.gait is None]
            why = "not tried: continuation lost the gait" + (
                f" at {math.degrees(min(lost, key=lambda p: abs(p.slope - s)).slope):.3f}"
                " deg" if lost else "")
            points.append(ScanPoint(s, None, why))
    return Scan(points, slopes[first[0]] if first is not None else None, branch, edges)


def _first_gait(model, slopes, order, guess, attempts, seeds, tried, note):
    """(grid index, Gait) of the first gait found (see ``scan``), or None; failures are
    kept in ``tried`` by grid index."""
    if guess is not None:
        i = order[0]
        try:
            return i, find_gait(model, slopes[i], np.asarray(guess, float))
        except GaitNotFound:
            pass
    if seeds:
        for i in order:
            for seed in seed_states(model, slopes[i]):
                try:
                    gait = find_gait(model, slopes[i], seed)
                except GaitNotFound:
                    continue
                _seed_cache_put(model, slopes[i], gait.z)
                return i, gait
    for i in order[:attempts]:
        note(f"searching for a gait at {math.degrees(slopes[i]):.3f} deg")
        try:
            return i, find_passive_gait(model, slopes[i], seeds=seeds)
        except GaitNotFound as err:
            tried[i] = ScanPoint(slopes[i], None, str(err), err.failure)
            note(f"{math.degrees(slopes[i]):.3f} deg: no gait")
    return None


def _continue(model, slope, gait, targets, resolution, max_step, record,
              follow_unstable=True):
    """Follow the gait at ``slope`` through ``targets`` (slopes, outward) in steps of at
    most ``max_step``, each Newton from the secant predictor of the last two gaits,
    halving the step on a failure; stops at the first slope within ``resolution`` of
    the last gait where Newton fails (recorded as lost)."""
    z, previous = gait.z, None     # previous: (slope, z) of the gait before
    for target in targets:
        while slope != target:
            h = math.copysign(min(abs(target - slope), max_step), target - slope)
            while True:
                trial = target if abs(h - (target - slope)) < 1e-15 else slope + h
                guess = z if previous is None else \
                    z + (z - previous[1]) * (trial - slope) / (slope - previous[0])
                try:
                    gait = find_gait(model, trial, guess)
                except GaitNotFound as err:
                    if abs(h) <= resolution:
                        record(ScanPoint(trial, None, str(err), err.failure))
                        return
                    h /= 2
                    continue
                record(ScanPoint(trial, gait))
                if not (follow_unstable or gait.stable):
                    return
                previous, slope, z = (slope, z), trial, gait.z
                break


def _stable_runs(branch):
    runs, run = [], []
    for p in branch:
        if p.gait is not None and p.gait.stable:
            run.append(p)
        else:
            if run:
                runs.append(run)
            run = []
    if run:
        runs.append(run)
    return runs


def _edges(model, found_at, slopes, resolution, record):
    """[lower Edge, upper Edge] of the widest stable run of the points in ``found_at``
    (which grows by the refinement's points), [] if none is stable."""
    branch = [found_at[s] for s in sorted(found_at)]
    runs = _stable_runs(branch)
    if not runs:
        return []
    run = max(runs, key=lambda r: r[-1].slope - r[0].slope)
    lo_window, hi_window = min(slopes), max(slopes)
    edges = []
    for side, inner in (("lower", run[0]), ("upper", run[-1])):
        index = branch.index(inner)
        outer_index = index - 1 if side == "lower" else index + 1
        outer = branch[outer_index] if 0 <= outer_index < len(branch) else None
        if outer is None:
            at_end = inner.slope in (lo_window, hi_window)
            edges.append(Edge(side, inner.slope, None, WINDOW_END if at_end else VANISHES,
                              _KIND_TEXT[WINDOW_END] if at_end else "continuation stopped"))
            continue
        inner, outer = _refine(model, inner, outer, resolution, record)
        if outer.gait is None:
            eig = _critical(inner.gait)
            edges.append(Edge(side, inner.slope, outer.slope, VANISHES,
                              f"the gait vanishes ({outer.failure or 'Newton fails'}); the "
                              f"last stable gait has max |eig| {abs(eig):.3f}", eig,
                              outer.failure))
        else:
            kind, eig = classify_instability(outer.gait)
            edges.append(Edge(side, inner.slope, outer.slope, kind,
                              f"{_KIND_TEXT[kind]}: |eig| {abs(eig):.3f} at "
                              f"{math.degrees(outer.slope):.3f} deg", eig))
    return edges


def _critical(gait: Gait) -> complex:
    eigenvalues = np.asarray(gait.eigenvalues, complex)
    return complex(eigenvalues[int(np.argmax(np.abs(eigenvalues)))])


def _refine(model, inner, outer, resolution, record):
    """Halve [inner (stable), outer (unstable or lost)] to ``resolution``, each Newton
    from the stable side's gait; returns the final (inner, outer)."""
    while abs(outer.slope - inner.slope) > resolution * (1 + 1e-9):
        mid = 0.5 * (inner.slope + outer.slope)
        try:
            gait = find_gait(model, mid, inner.gait.z)
            point = ScanPoint(mid, gait)
        except GaitNotFound as err:
            point = ScanPoint(mid, None, str(err), err.failure)
        record(point)
        if point.gait is not None and point.gait.stable:
            inner = point
        else:
            outer = point
    return inner, outer
