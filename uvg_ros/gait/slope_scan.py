"""Slope scans: a passive gait continued over a grid of slopes, and the stable range
among them with how each of its ends loses stability (``scan``; the first gait comes
from ``gait.passive``'s search). Slopes are in rad (``a < 0`` is downhill).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uvg_ros import progress
from uvg_ros.gait.passive import find_passive_gait, seed_states, store_seed
from uvg_ros.gait.poincare import Gait, GaitNotFound, find_gait
from uvg_ros.model.equations import BipedModel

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


def slope_count(start_deg: float, end_deg: float, step_deg: float) -> int:
    """How many slopes :func:`slope_grid_deg` lists (known before any is made)."""
    return int(math.floor(abs(end_deg - start_deg) / abs(step_deg) + 1e-9)) + 1


def slope_grid_deg(start_deg: float, end_deg: float, step_deg: float) -> list[float]:
    """The slopes (deg) a scan tries: from ``start_deg`` to ``end_deg`` inclusive every
    ``|step_deg|``, in either direction (the end is kept when the step divides the
    window to within 1e-9 of a step)."""
    step = abs(step_deg)
    count = slope_count(start_deg, end_deg, step)
    direction = 1.0 if end_deg >= start_deg else -1.0
    return [start_deg + direction * i * step for i in range(count)]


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
    return Scan(_grid_points(slopes, found_at, tried, branch),
                slopes[first[0]] if first is not None else None, branch, edges)


def _grid_points(slopes, found_at, tried, branch) -> list:
    """A ScanPoint per grid slope: the continuation's, the first-gait search's failure,
    or why it was not tried."""
    points = []
    lost = [p for p in branch if p.gait is None]
    for i, s in enumerate(slopes):
        if s in found_at:
            points.append(found_at[s])
        elif i in tried:
            points.append(tried[i])
        else:
            why = "not tried: continuation lost the gait" + (
                f" at {math.degrees(min(lost, key=lambda p: abs(p.slope - s)).slope):.3f}"
                " deg" if lost else "")
            points.append(ScanPoint(s, None, why))
    return points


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
                store_seed(model, slopes[i], gait.z)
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
