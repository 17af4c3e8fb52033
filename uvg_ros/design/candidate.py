"""Candidate designs: the start design with named parameters set to a vector.

With ``foot.radius`` or ``foot.offset`` (the arc's centre ahead of the tibia axis), or
with ``tibia.length``, the foot becomes an arc of that radius through the start foot's
angular span with its lowest point where the start foot's was relative to the tibia's
end (the start foot's points are fitted by a circle for the defaults). ``scale`` scales
the whole design geometrically (``scaled``).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from uvg_ros.design.space import DERIVED, get_dotted, set_dotted
from uvg_ros.model import params as params_mod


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
            set_dotted(data, name, value)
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
            out.append(float(get_dotted(data, name)))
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
