"""A push at the hip: an impulse (N s) in one instant, the stance foot held by the
ground, as the heelstrike's impact holds its new stance foot.

A horizontal or vertical impulse ``P`` at the hip enters the equations as the
generalised impulse ``[P_x, P_y, 0, ...]`` (the hip's position is q's first two
coordinates, so a force there does virtual work ``P . dx_h`` only). The stance foot's
rolling constraint stays satisfied through the ground's impulse, and a knee resting on
its cap acts as a rigid stop against what the impulse adds while it presses the knee
there (``BipedModel.heelstrike``'s rules and solve, on the rates' change).

The ground's impulse may come out pulling (negative normal): in the impulsive limit a
push's duration, over which the weight presses the foot down, is zero, so the contact is
held as bilateral for the instant and the flow after it decides. If the push left the
body moving so that the stance foot's normal force turns negative, the simulator ends
the run as a fall there, as for any other lift-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvg_ros.errors import UvgError
from uvg_ros.model.names import HIP


@dataclass(frozen=True)
class PushOutcome:
    dq: np.ndarray               # rates just after the push
    ground_impulse: np.ndarray   # (x, y) N s the ground gives the stance foot
    energy_change_j: float       # kinetic energy after minus before


def hip_push(model, q, dq, stance: int, impulse) -> PushOutcome:
    """The state's rates after ``impulse`` (x, y) N s at the hip, in stance ``stance``."""
    impulse = np.asarray(impulse, float)
    if impulse.shape != (2,) or not np.all(np.isfinite(impulse)):
        raise UvgError(f"a hip push is a finite (x, y) impulse in N s (got {impulse})")
    q, dq = np.asarray(q, float), np.asarray(dq, float)
    external = np.zeros(model.n)
    external[HIP] = impulse
    # The impact's solve on the change of the rates alone: the stance foot's constraint
    # and a pressed cap hold their rates as they were (a cap stops what the push adds
    # to its knee, not the motion the knee already had), so a zero push changes nothing.
    change, ground = model.heelstrike(q, np.zeros_like(dq), stance, external=external)
    dq_plus = dq + change
    before, after = model.kinetic_energy(q, dq), model.kinetic_energy(q, dq_plus)
    return PushOutcome(dq_plus, np.asarray(ground, float), after - before)


def impulse_at(magnitude: float, direction_deg: float) -> np.ndarray:
    """(x, y) of an impulse of ``magnitude`` N s, ``direction_deg`` from the walking
    direction (+x; 90: upwards)."""
    angle = math.radians(direction_deg)
    return magnitude * np.array([math.cos(angle), math.sin(angle)])
