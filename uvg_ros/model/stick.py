"""Stick-figure points of the biped (NumPy, ground frame), for markers and plots.

``stick_points(model, q)`` -> {"leg1": (3, 2), "leg2": (3, 2), "torso": (2, 2) or
absent}: hip -> knee (tibia origin) -> lowest foot point per leg, hip -> torso tip. The
knee comes from the model's own four-bar (``BipedModel.knee.tibia_origin``), the foot
point from ``BipedModel.foot_point``, so the figure is the model's kinematics.
"""

from __future__ import annotations

import math

import numpy as np

from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import HIP, TORSO, leg_joints


def _rot(theta: float, p) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])


def stick_points(model: BipedModel, q) -> dict[str, np.ndarray]:
    """Link end points (m, ground frame: x along the ground, y its normal)."""
    q = np.asarray(q, float)
    hip = q[HIP]
    out = {}
    for leg in (1, 2):
        f, k = leg_joints(leg)
        knee = hip + _rot(q[f], model.knee.tibia_origin(q[k], np))
        # generated C where there is a compiler: ~5 us instead of CasADi's 24 (biped_sim
        # draws the figure inside its 1 kHz loop)
        foot = np.asarray(model.fast_kinematics[("foot_point", leg)](q)).ravel()
        out[f"leg{leg}"] = np.array([hip, knee, foot])
    if model.params.torso is not None:
        length = model.params.torso.length
        tip = hip + length * np.array([math.cos(q[TORSO]), math.sin(q[TORSO])])
        out["torso"] = np.array([hip, tip])
    return out
