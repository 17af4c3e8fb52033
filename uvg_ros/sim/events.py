"""The hybrid events of single stance: named guards, and what their crossings mean.

A guard watches one named signal of the state (``Signals``) against a limit:

    value = sign * (signal - limit)

Sign convention: ``value > 0`` while the walker is where the guard allows it (swing foot
above the ground, hip high enough, knee within its limit, stance foot on its contour and
pressed onto the ground); the event is ``value`` crossing zero downwards
(``direction = -1``, as SciPy's ``solve_ivp`` counts directions), and every guard is
terminal (integration stops there). A value already below zero when a phase starts is a
failure at once.

``heelstrike`` (``kind`` None) is the one guard whose crossing is not a failure by itself:
``touchdown`` decides whether the swing foot landed ahead (the heelstrike: impact and leg
switch follow), passed through the ground (the compass-gait convention), scuffed, or
was the trailing foot touching down again. A crossing of any other guard is the failure
``kind`` with ``describe``'s one-line detail.

The signals are the model's event vector ``events_z[stance](z)`` (its components named by
``uvg_ros.model.names.EVENTS``), the swing knee angle from z and the stance foot's normal
force from ``grf[stance](z, u, a)``. ``stance_signals`` and ``Guard.value`` are arithmetic
and indexing only, so the same definitions evaluate floats here and CasADi symbols for
generated code.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import EVENTS, angle_index, leg_joints, other_leg

#: Failure kinds a run can end with (``Failure.kind``; SimStatus values).
FALL, SCUFF, KNEE_BUCKLE, NO_LIFTOFF, NONFINITE = (
    "fall", "scuff", "knee_buckle", "no_liftoff", "nonfinite")
FAILURES = (FALL, SCUFF, KNEE_BUCKLE, NO_LIFTOFF, NONFINITE)

#: ``touchdown`` outcomes that are not failures.
HEELSTRIKE, PASS = "heelstrike", "pass"

#: A heelstrike needs a step of at least this fraction of the leg length when the design
#: does not check scuffing: nearer crossings (feet side by side at mid-stance, as rigid
#: legs have) are passed through.
MIN_STEP_FRACTION = 0.05
#: s: a touchdown behind the stance foot this soon after the impact is the trailing foot
#: that never left the ground, not a scuff of the swing.
RETOUCH_TIME = 0.05


class Signals(NamedTuple):
    """What the guards read at one state of single stance (the first five fields are the
    event vector's components, in ``EVENTS`` order)."""

    swing_height: float   # m, the swing foot's lowest point above the ground
    swing_ahead: float    # m, that point's x minus the stance foot's contact x
    hip_height: float     # m
    stance_knee: float    # rad, stance knee flexion
    stance_normal: float  # rad, stance foot's ground-normal angle beta (tibia frame)
    swing_knee: float     # rad, swing knee flexion
    normal_force: float   # N, ground reaction on the stance foot along the ground normal


def stance_signals(events, z, lam, stance: int) -> Signals:
    """Signals of stance leg ``stance`` from its event vector ``events_z[stance](z)``
    (len(EVENTS),), the minimal state z and the stance GRF ``lam`` = [tangential, normal,
    ...] (N); floats or CasADi symbols."""
    named = {name: events[i] for i, name in enumerate(EVENTS)}
    swing_knee = z[angle_index(leg_joints(other_leg(stance))[1])]
    return Signals(**named, swing_knee=swing_knee, normal_force=lam[1])


def signals_at(model: BipedModel, stance: int, z, u=None, slope: float = 0.0) -> Signals:
    """Signals at minimal state z (2 n_angles,) under generalised forces u (n,; default
    none) on ``slope`` (rad), evaluated with the model's compiled functions."""
    z = np.asarray(z, float)
    u = np.zeros(model.n) if u is None else np.asarray(u, float)
    events = np.asarray(model.fast[("events_z", stance)](z), float).ravel()
    lam = np.asarray(model.fast[("grf", stance)](z, u, slope), float).ravel()
    return stance_signals(events, z, lam, stance)


@dataclass(frozen=True)
class Guard:
    """One named guard: ``value(s) = sign * (s.<signal> - limit)``, > 0 allowed, its
    downward zero crossing the event; ``kind`` is the failure a crossing is (None: the
    heelstrike guard, see ``touchdown``)."""

    name: str
    signal: str      # a Signals field
    sign: float      # +1: allowed above the limit, -1: allowed below it
    limit: float     # in the signal's unit
    kind: str | None
    detail: Callable[[Signals], str] = field(repr=False, compare=False)
    direction: int = -1
    terminal: bool = True

    def value(self, s: Signals):
        """The guard's value at signals ``s`` (float, or a CasADi expression)."""
        return self.sign * (getattr(s, self.signal) - self.limit)

    def describe(self, s: Signals) -> str:
        """One-line account of a crossing at signals ``s`` (a failure's detail)."""
        return self.detail(s)

    def reversed(self, name: str) -> Guard:
        """The same signal and limit with the allowed side exchanged: it fires where this
        guard's value crosses zero upwards."""
        return replace(self, name=name, sign=-self.sign)


def _touch_detail(s: Signals) -> str:
    side = "ahead of" if s.swing_ahead > 0 else "behind"
    return (f"swing foot reached the ground {abs(s.swing_ahead) * 1000:.1f} mm {side} "
            "the stance foot")


def stance_guards(model: BipedModel, fall_height: float, buckle_deg: float) -> tuple[Guard, ...]:
    """The guards of single stance, heelstrike first, then the failures in the order
    they are checked. ``fall_height``: fraction of the leg length below which the hip
    has fallen; ``buckle_deg``: stance knee flexion (deg) that counts as buckling."""
    fall_y = fall_height * model.params.leg_length
    beta_lo, beta_hi = model.foot.beta_range
    knee_hi = math.radians(model.params.knee.range_deg[1])
    return (
        Guard("heelstrike", "swing_height", 1.0, 0.0, None, _touch_detail),
        Guard("hip_low", "hip_height", 1.0, fall_y, FALL,
              lambda s: f"hip height {s.hip_height:.3f} m below {fall_y:.3f} m"),
        Guard("stance_knee_buckle", "stance_knee", -1.0, math.radians(buckle_deg), KNEE_BUCKLE,
              lambda s: f"stance knee flexed to {math.degrees(s.stance_knee):.1f} deg "
                        f"(limit {buckle_deg:g} deg)"),
        Guard("off_heel", "stance_normal", 1.0, beta_lo, FALL,
              lambda s: "stance foot rolled off its heel"),
        Guard("off_toe", "stance_normal", -1.0, beta_hi, FALL,
              lambda s: "stance foot rolled off its toe"),
        Guard("foot_lifts", "normal_force", 1.0, 0.0, FALL,
              lambda s: "stance foot's normal force turned negative (the foot lifts)"),
        Guard("swing_knee_range", "swing_knee", -1.0, knee_hi, KNEE_BUCKLE,
              lambda s: "swing knee flexed past the knee's range "
                        f"({math.degrees(knee_hi):.0f} deg)"),
    )


def touchdown(s: Signals, since_impact: float, *, below: bool, leg_length: float,
              scuff_check: bool) -> tuple[str, str]:
    """What a crossing of the heelstrike guard (or, while the swing foot is below the
    ground, of its reverse) means: (HEELSTRIKE or PASS, "") or (failure kind, detail).

    ``since_impact``: s since the step began; ``below``: the foot went through the ground
    at an earlier crossing of this step and is now coming back up.
    """
    near = s.swing_ahead <= MIN_STEP_FRACTION * leg_length
    if below or (near and not scuff_check):
        return PASS, ""
    if s.swing_ahead > 0:
        return HEELSTRIKE, ""
    if since_impact < RETOUCH_TIME:
        return NO_LIFTOFF, ("trailing foot touched the ground again "
                            f"{since_impact:.3f} s after the impact")
    return SCUFF, (f"swing foot hit the ground {abs(s.swing_ahead) * 1000:.1f} mm "
                   "behind the stance foot")
