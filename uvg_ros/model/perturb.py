"""Model error: a design whose masses, inertias, COM positions and lengths are scaled,
for controllers that believe it while the simulator keeps the true design.

``perturbed(params, {"mass": 1.1, "tibia.length": 0.95})`` scales a quantity of every
body (``"mass"``) or of one (``"femur.mass"``). A body's length scales the geometry
drawn in its own frame with it: the femur's length moves the knee's femur-side anchor
(it sits at the femur's distal end), the tibia's length scales the foot's contour (in
the tibia frame), so the leg is longer, not just relabelled. The knee's own ligament
points are not scaled: they describe the joint, not the link. ``perturbed`` with every
factor 1 returns the design unchanged (equal, the same fingerprint).
"""

from __future__ import annotations

import math
from dataclasses import replace

from uvg_ros.errors import UvgError
from uvg_ros.model.params import BipedParams

BODIES = ("hip", "femur", "tibia", "torso")
QUANTITIES = ("mass", "inertia", "com", "length")
#: What each body has (the hip is a point mass).
HAS = {"hip": ("mass",), "femur": QUANTITIES, "tibia": QUANTITIES, "torso": QUANTITIES}


def _factors_by_body(factors) -> dict[str, dict[str, float]]:
    by_body: dict[str, dict[str, float]] = {b: {} for b in BODIES}
    for key, value in factors.items():
        body, _, quantity = key.rpartition(".")
        if quantity not in QUANTITIES or (body and body not in BODIES):
            raise UvgError(f"model error {key!r}: expected QUANTITY or BODY.QUANTITY with "
                           f"QUANTITY one of {', '.join(QUANTITIES)} and BODY one of "
                           f"{', '.join(BODIES)}")
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise UvgError(f"model error {key!r}: a factor must be a number > 0 "
                           f"(got {value!r})")
        for b in [body] if body else BODIES:
            if quantity in HAS[b]:
                by_body[b][quantity] = by_body[b].get(quantity, 1.0) * float(value)
            elif body:
                raise UvgError(f"model error {key!r}: the {b} has no {quantity}")
    return by_body


def _scaled_link(link, f: dict):
    return replace(link, **{k: getattr(link, k) * f[k] for k in f})


def _scaled_points(points, s: float):
    return tuple(tuple(s * c for c in p) for p in points)


def _scaled_foot(foot, s: float):
    return replace(foot, points=_scaled_points(foot.points, s),
                   center=tuple(s * c for c in foot.center), radius=foot.radius * s,
                   position=tuple(s * c for c in foot.position))


def perturbed(params: BipedParams, factors) -> BipedParams:
    """``params`` with each named quantity multiplied by its factor (see the module)."""
    f = _factors_by_body(factors)
    out = replace(params, hip_mass=params.hip_mass * f["hip"].get("mass", 1.0),
                  femur=_scaled_link(params.femur, f["femur"]),
                  tibia=_scaled_link(params.tibia, f["tibia"]))
    tibia_length = f["tibia"].get("length", 1.0)
    if tibia_length != 1.0:
        out = replace(out, foot=_scaled_foot(params.foot, tibia_length))
    if params.torso is not None:
        out = replace(out, torso=_scaled_link(params.torso, f["torso"]))
    elif f["torso"] and any(k.startswith("torso.") for k in factors):
        raise UvgError("model error: this design has no torso to scale")
    for link in ("femur", "tibia") + (("torso",) if out.torso else ()):
        body = getattr(out, link)
        if body.com > body.length:
            raise UvgError(f"model error: the {link}'s COM ({body.com:g} m) would lie "
                           f"beyond its length ({body.length:g} m)")
    return out
