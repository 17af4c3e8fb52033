"""Crossed four-bar (cruciate-ligament) knee, with the pin knee as a special case.

Two ligaments of fixed length join femur points ``A_i`` (femur frame) to tibia points
``B_i`` (tibia frame). For a knee flexion ``th_k`` the tibia's orientation relative to
the femur is ``-th_k``, so each ligament puts the tibia origin ``p`` on a circle:
``|A_i - R(-th_k) B_i - p| = L_i``. Loop closure is the intersection of the two circles,
in closed form; the branch is the one that puts the tibia at the femur's distal end at
zero flexion.

A pin knee at K is the degenerate four-bar ``A_1 = K, B_2 = 0``: both circles pass
through K for every flexion, so the same closed form returns K (the second ligament
ends are placed so that the circles never become tangent over the knee's range).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvg_ros.errors import ParameterError


@dataclass(frozen=True)
class FourBar:
    """Ligament ends (m): ``femur_points`` in the femur frame, ``tibia_points`` in the
    tibia frame; ``lengths`` (m); ``branch`` is +1 or -1."""

    femur_points: tuple
    tibia_points: tuple
    lengths: tuple
    branch: float

    def tibia_origin(self, theta_k, m=np):
        """Tibia origin in the femur frame (m) at flexion ``theta_k`` (rad)."""
        c, s = m.cos(theta_k), m.sin(theta_k)
        centres = []
        for (ax, ay), (bx, by) in zip(self.femur_points, self.tibia_points, strict=True):
            # R(-th_k) B = (c bx + s by, -s bx + c by)
            centres.append((ax - (c * bx + s * by), ay - (-s * bx + c * by)))
        (x1, y1), (x2, y2) = centres
        l1, l2 = self.lengths
        dx, dy = x2 - x1, y2 - y1
        d2 = dx * dx + dy * dy
        d = m.sqrt(d2)
        along = (l1 * l1 - l2 * l2 + d2) / (2 * d)
        across = self.branch * m.sqrt(l1 * l1 - along * along)
        return (x1 + (along * dx - across * dy) / d, y1 + (along * dy + across * dx) / d)

    def closure_margin(self, theta_k):
        """How far (m) the two circles are from losing their intersection; > 0 closes."""
        c, s = math.cos(theta_k), math.sin(theta_k)
        (a1, a2), (b1, b2) = self.femur_points, self.tibia_points
        c1 = np.array(a1) - np.array([c * b1[0] + s * b1[1], -s * b1[0] + c * b1[1]])
        c2 = np.array(a2) - np.array([c * b2[0] + s * b2[1], -s * b2[0] + c * b2[1]])
        d = float(np.linalg.norm(c2 - c1))
        l1, l2 = self.lengths
        return min(l1 + l2 - d, d - abs(l1 - l2))

    @classmethod
    def from_params(cls, params) -> FourBar:
        knee, lf = params.knee, params.femur.length
        distal = np.array([0.0, -lf])
        if knee.type == "fourbar":
            femur_pts = [distal + np.array(p) for p in knee.femur_points]
            tibia_pts = [np.array(p) for p in knee.tibia_points]
        else:
            lo, hi = (math.radians(v) for v in knee.range_deg)
            if knee.type == "pin" and hi - lo >= math.radians(170.0):
                raise ParameterError("knee.range_deg: a pin knee's range must be narrower "
                                     "than 170 deg")
            gamma = 0.5 * (lo + hi) if knee.type == "pin" else 0.0
            r = 0.05 * lf
            femur_pts = [distal, distal + np.array([0.0, r])]
            tibia_pts = [r * np.array([math.cos(gamma), math.sin(gamma)]), np.zeros(2)]
        lengths = tuple(float(np.linalg.norm(a - distal - b))
                        for a, b in zip(femur_pts, tibia_pts, strict=True))
        if min(lengths) <= 1e-9:
            raise ParameterError("knee: a ligament has zero length at zero flexion")
        as_tuple = (tuple(map(tuple, map(np.ndarray.tolist, femur_pts))),
                    tuple(map(tuple, map(np.ndarray.tolist, tibia_pts))))
        branch = None
        for sign in (1.0, -1.0):
            bar = cls(*as_tuple, lengths, sign)
            if bar.closure_margin(0.0) <= 0:
                raise ParameterError("knee: the four-bar is degenerate at zero flexion "
                                     "(ligament circles tangent)")
            if np.allclose(bar.tibia_origin(0.0), distal, atol=1e-9):
                branch = sign
                break
        if branch is None:  # cannot happen for lengths taken at zero flexion
            raise ParameterError("knee: the four-bar does not close at zero flexion")
        bar = cls(*as_tuple, lengths, branch)
        if knee.type != "rigid":
            lo, hi = knee.range_deg
            for deg in np.linspace(lo, hi, 271):
                margin = bar.closure_margin(math.radians(deg))
                if margin <= 1e-6 * lf:
                    raise ParameterError(
                        f"knee: the four-bar cannot close at flexion {deg:.1f} deg, inside "
                        f"knee.range_deg {list(knee.range_deg)} (ligament circles "
                        f"{'apart' if margin < 0 else 'tangent'}); change the ligament "
                        "points or the range")
        return bar
