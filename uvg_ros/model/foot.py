"""Convex rolling feet described by a support function.

A convex foot contour in the tibia frame is described by its support function
``h(beta) = max_p p . n(beta)`` with ``n(beta) = (cos beta, sin beta)`` the outward
normal. We use a truncated Fourier series

    h(beta) = a0 + sum_k (a_k cos k beta + b_k sin k beta),

which gives everything rolling needs in closed form (so the same expressions serve
NumPy and CasADi):

* contact point with outward normal ``n(beta)``: ``c = h n + h' t``, ``t = (-sin, cos)``;
* radius of curvature ``rho = h + h''`` (convex where ``rho >= 0``);
* rolled arc length ``S(beta) = integral rho d beta``.

A circle of radius R centred at (cx, cy) is exactly ``a0 = R, a1 = cx, b1 = cy``; a point
foot at p is ``a0 = 0, a1 = px, b1 = py``. Foot point sets are fitted by least squares
so that the smooth contour passes through (or near) every point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uvg_ros.errors import ParameterError
from uvg_ros.model.cache import cache_file, scipy_version


@dataclass(frozen=True)
class Foot:
    """Support-function foot: ``a0`` (m), ``a``/``b`` Fourier coefficients for k = 1..K
    (m), usable outward-normal range ``beta_range`` (rad, tibia frame)."""

    a0: float
    a: tuple
    b: tuple
    beta_range: tuple
    fit_error: float = 0.0

    # -- closed-form geometry, generic over numpy / casadi (module ``m``) -------------
    def _terms(self):
        """(k, a_k, b_k) for k = 1..K."""
        return [(k, ak, bk) for k, (ak, bk) in enumerate(zip(self.a, self.b, strict=True), 1)]

    def support(self, beta, m=np):
        return self.a0 + sum(ak * m.cos(k * beta) + bk * m.sin(k * beta)
                             for k, ak, bk in self._terms())

    def support_d(self, beta, m=np):
        return sum(k * (-ak * m.sin(k * beta) + bk * m.cos(k * beta))
                   for k, ak, bk in self._terms())

    def contact_point(self, beta, m=np):
        """Contour point (tibia frame, m) whose outward normal is at angle beta."""
        h, dh = self.support(beta, m), self.support_d(beta, m)
        c, s = m.cos(beta), m.sin(beta)
        return h * c - dh * s, h * s + dh * c

    def curvature_radius(self, beta, m=np):
        return self.a0 + sum((1 - k * k) * (ak * m.cos(k * beta) + bk * m.sin(k * beta))
                             for k, ak, bk in self._terms())

    def arc_length(self, beta, m=np):
        """Contour length (m) from beta = 0 to beta (an antiderivative of rho)."""
        out = self.a0 * beta
        for k, ak, bk in self._terms():
            if k > 1:
                out = out + (1 - k * k) * (ak * m.sin(k * beta) - bk * (m.cos(k * beta) - 1)) / k
        return out

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_params(cls, foot) -> Foot:
        if foot.type == "point":
            px, py = foot.position
            return cls(0.0, (px,), (py,), (math.radians(-179.0), math.radians(-1.0)))
        if foot.type == "arc":
            cx, cy = foot.center
            return cls(foot.radius, (cx,), (cy,), tuple(math.radians(v) for v in foot.range_deg))
        return fit_points(np.asarray(foot.points, dtype=float), foot.fit_order)


def _hull(points):
    """Convex hull vertex indices in counter-clockwise order (monotone chain)."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))

    def cross(o, a, b):
        return ((points[a][0] - points[o][0]) * (points[b][1] - points[o][1])
                - (points[a][1] - points[o][1]) * (points[b][0] - points[o][0]))

    lower, upper = [], []
    for i in order:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], i) <= 0:
            lower.pop()
        lower.append(i)
    for i in reversed(order):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], i) <= 0:
            upper.pop()
        upper.append(i)
    return lower[:-1] + upper[:-1]


def fit_points(points: np.ndarray, order: int = 2) -> Foot:
    """Fit a smooth convex contour through a foot's points (tibia frame, m).

    The points are the ground-facing contour; they must be >= 3 distinct, not collinear,
    and every one a vertex of their convex hull. The hull edge facing the knee (outward
    normal most along +y) closes the contour and is not part of it.

    A fit is kept in the design cache, keyed by the points, the order, this module's
    source and NumPy's and SciPy's versions, and read back bit for bit (a changed fit
    never reuses an old one; any edit here costs one fit per design). Loading a design
    is then a file read, not SciPy's optimiser: importing it alone took ~0.4 s of each
    of the five processes of ``uvg-ros run``, which start together on two cores.
    """
    points = np.asarray(points, dtype=float)
    entry = cache_file("foot_fits", order, list(points.shape), np.__version__,
                       scipy_version(), Path(__file__).read_bytes(),
                       np.ascontiguousarray(points, dtype="<f8").tobytes())
    return entry.get_or_make(lambda: _fit_points(points, order),
                             lambda record: _foot_from_record(record, order), _foot_record)


def _foot_record(foot: Foot) -> dict:
    return {"a0": foot.a0, "a": list(foot.a), "b": list(foot.b),
            "beta_range": list(foot.beta_range), "fit_error": foot.fit_error}


def _foot_from_record(record, order: int) -> Foot | None:
    """The Foot a cache record holds, None if it is not one (damaged, other order);
    raises one of ``cache.MALFORMED`` for a record of the wrong shape."""
    a, b = tuple(float(v) for v in record["a"]), tuple(float(v) for v in record["b"])
    lo, hi = (float(v) for v in record["beta_range"])
    foot = Foot(float(record["a0"]), a, b, (lo, hi), float(record["fit_error"]))
    if len(a) != len(b) or not 1 <= len(a) <= max(order, 1) or not np.all(
            np.isfinite([foot.a0, *a, *b, lo, hi, foot.fit_error])):
        return None
    return foot


def _ground_contour(points: np.ndarray, key: str) -> np.ndarray:
    """The ground-facing contour of a foot's points (counter-clockwise, the hull edge
    facing the knee dropped), after checking they can define a convex foot."""
    distinct = np.unique(np.round(points, 12), axis=0)
    if len(distinct) < 3:
        raise ParameterError(f"{key}: a foot needs at least 3 distinct points "
                             f"(got {len(distinct)})")
    if len(distinct) < len(points):
        raise ParameterError(f"{key}: repeated points")
    scale = float(np.ptp(points, axis=0).max())
    centred = points - points.mean(axis=0)
    if np.linalg.svd(centred, compute_uv=False)[-1] <= 1e-9 * scale:
        raise ParameterError(f"{key}: the points are collinear and cannot define a convex foot")
    hull = _hull(points.tolist())
    inside = sorted(set(range(len(points))) - set(hull))
    if inside:
        i = inside[0]
        raise ParameterError(f"{key}[{i}] = {points[i].tolist()} lies inside the convex hull "
                             f"of the others (or on a straight edge): not a convex contour")
    # Drop the hull edge that faces the knee; what remains is the ground contour.
    n = len(hull)
    edge_normal_y = []
    for j in range(n):
        p, r = points[hull[j]], points[hull[(j + 1) % n]]
        edge = r - p
        edge_normal_y.append(-edge[0] / np.linalg.norm(edge))  # outward normal of a CCW edge
    top = int(np.argmax(edge_normal_y))
    contour = [hull[(top + 1 + j) % n] for j in range(n)]  # CCW from the top edge's end
    return points[contour]


def _fit_points(points: np.ndarray, order: int) -> Foot:
    """The least-squares fit of ``fit_points`` (not cached)."""
    key = "foot.points"
    scale = float(np.ptp(points, axis=0).max())
    pts = _ground_contour(points, key)
    # Initial guess: algebraic (Kasa) circle, normals from it.
    A = np.column_stack([2 * pts[:, 0], 2 * pts[:, 1], np.ones(len(pts))])
    rhs = (pts ** 2).sum(axis=1)
    cx, cy, k0 = np.linalg.lstsq(A, rhs, rcond=None)[0]
    radius = math.sqrt(max(k0 + cx * cx + cy * cy, 1e-12))
    beta0 = np.unwrap(np.arctan2(pts[:, 1] - cy, pts[:, 0] - cx))
    order = max(1, min(order, (len(pts) - 1) // 2))

    def unpack(z):
        a0, rest = z[0], z[1:1 + 2 * order]
        return Foot(a0, tuple(rest[0::2]), tuple(rest[1::2]), (0.0, 0.0)), z[1 + 2 * order:]

    def residual(z):
        foot, betas = unpack(z)
        x, y = foot.contact_point(betas)
        return np.concatenate([x - pts[:, 0], y - pts[:, 1]])

    z0 = np.concatenate([[radius, cx, cy], np.zeros(2 * (order - 1)), beta0])
    from scipy.optimize import least_squares  # here: ~0.4 s (cached above)

    sol = least_squares(residual, z0, xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    foot, betas = unpack(sol.x)
    error = float(np.abs(sol.fun).max())
    lo, hi = float(min(betas[0], betas[-1])), float(max(betas[0], betas[-1]))
    foot = Foot(foot.a0, foot.a, foot.b, (lo, hi), error)
    if error > 1e-3 * max(scale, 1e-3) + 1e-9:
        raise ParameterError(f"{key}: no smooth convex contour of order {order} passes near "
                             f"the points (worst miss {error * 1000:.2f} mm); "
                             "raise foot.fit_order or smooth the points")
    grid = np.linspace(lo, hi, 400)
    rho = foot.curvature_radius(grid)
    if rho.min() < 0 or np.any(np.diff(betas) <= 0):
        where = math.degrees(grid[int(np.argmin(rho))])
        raise ParameterError(f"{key}: the fitted contour is not convex (radius of curvature "
                             f"{rho.min():.3g} m near normal angle {where:.1f} deg); "
                             "lower foot.fit_order or add points")
    return foot
