"""Swing-foot clearance of a gait, measured the one way every gait is judged (UVG walks,
passive gaits, TOPT plans, NMPC walks).

The floor of the benchmark's clearance rule (TOPT's eq. 21, ``optim.problem.
cst_clearance``) is a sine over the step, ``y_swing(t) >= c sin(pi t / T)``: zero at
lift-off and heelstrike, peaking at ``c`` metres mid-step. A gait's clearance is the
highest such floor it clears,

    min_clearance = min over 0 < t < T of  y_swing(t) / sin(pi t / T)     (m)

so a gait meets ``--clearance c`` exactly when its clearance is at least ``c``; at
mid-step it is the swing foot's height itself. ``y_swing`` is the height of the swing
foot's lowest point from the model's own foot contour (``BipedModel.events``, the
function the simulator's heelstrike guard and TOPT's constraint use), so the three
agree by construction.
"""

from __future__ import annotations

import math

import numpy as np

from uvg_ros.model.equations import BipedModel

#: A floor (m) UVG's gait on config/biped.yaml clears at every a* of the default sweep
#: (-0.40 .. -1.50 deg in 0.05 deg steps, 20-step walks): its lowest clearance is
#: 0.11 mm at -0.40 deg (0.24 m/s), rising with |a*| to 3.2 mm at -1.50 deg, always at
#: mid-swing (phase 0.45-0.49), where the swing foot passes the stance foot. A foot a
#: tenth of a millimetre above a level floor is a robot that trips on any real one:
#: this floor keeps the rule the same for every gait, not a safe one.
UVG_SWEEP_FLOOR_M = 1e-4

#: Component of ``BipedModel.events[leg](q)``: the swing foot's lowest point's height (m).
SWING_HEIGHT = 0

#: Samples closer than this fraction of the step to lift-off or heelstrike are left out
#: of the ratio: there both height and floor are zero (the event samples themselves).
END_FRACTION = 1e-6


def swing_heights(model: BipedModel, q: np.ndarray, stance: int) -> np.ndarray:
    """Height (m) of the swing foot's lowest point at full coordinates q (K, n), leg
    ``stance`` in stance."""
    events = model.events[stance]
    return np.array([float(events(row)[SWING_HEIGHT]) for row in np.atleast_2d(q)])


def floor_ratio(times: np.ndarray, heights: np.ndarray,
                span: tuple[float, float] | None = None) -> tuple[float, float]:
    """(clearance m, phase in [0, 1] where it is met) of swing heights (K,) sampled at
    times (K,) over one step from lift-off to heelstrike, ``span`` (s; default the
    first and last sample's times)."""
    times, heights = np.asarray(times, float), np.asarray(heights, float)
    start, end = span if span is not None else (times[0], times[-1])
    if not end > start:
        raise ValueError("a step's clearance needs a step of positive duration")
    phase = (times - start) / (end - start)
    inside = (phase > END_FRACTION) & (phase < 1 - END_FRACTION)
    if not inside.any():
        return math.nan, math.nan
    ratio = heights[inside] / np.sin(math.pi * phase[inside])
    worst = int(np.argmin(ratio))
    return float(ratio[worst]), float(phase[inside][worst])


def step_clearance(model: BipedModel, times: np.ndarray, q: np.ndarray, stance: int,
                   span: tuple[float, float] | None = None) -> float:
    """Clearance (m, module docstring) of one step: times (K,) s, full coordinates
    q (K, n), leg ``stance`` in stance throughout; ``span`` as ``floor_ratio``."""
    return floor_ratio(times, swing_heights(model, q, stance), span)[0]


def minimal_step_clearance(model: BipedModel, times: np.ndarray, states: np.ndarray,
                           period: float | None = None, stance: int = 1) -> float:
    """Clearance (m) of one step given as minimal states (2 n_a, K) at times (K,) s
    from its start (a TOPT plan's interpolant, a ``optim.solution.Guess``), ``period``
    s long (default: to the last sample), leg ``stance`` in stance."""
    reconstruct = model.reconstruct[stance]
    q = np.array([np.asarray(reconstruct(z)[0]).ravel()
                  for z in np.asarray(states, float).T])
    span = None if period is None else (0.0, float(period))
    return step_clearance(model, times, q, stance, span)


def trajectory_clearances(model: BipedModel, traj, first_step: int = 0,
                          last_step: int | None = None) -> list[float]:
    """Clearance (m) of each whole step of a simulated ``Trajectory`` between heelstrikes
    ``first_step`` and ``last_step`` (indices as ``metrics.cot.trajectory_cot``: step 0
    is the run's start, which counts as a lift-off)."""
    events = [float(traj.t[0])] + [e.time for e in traj.steps]
    stances = [int(traj.stance[0])] + [e.new_stance for e in traj.steps]
    last_step = len(traj.steps) if last_step is None else last_step
    out = []
    for i in range(first_step, last_step):
        t0, t1, stance = events[i], events[i + 1], stances[i]
        # the samples at the heelstrikes carry the new stance leg: the step's span
        # comes from the events, not from its first and last samples
        mask = (traj.t >= t0) & (traj.t <= t1) & (traj.stance == stance)
        out.append(step_clearance(model, traj.t[mask], traj.q[mask], stance, (t0, t1)))
    return out


def trajectory_clearance(model: BipedModel, traj, first_step: int = 0,
                         last_step: int | None = None) -> float:
    """The lowest clearance (m) over the whole steps ``first_step`` .. ``last_step`` of a
    simulated ``Trajectory`` (NaN if there is no whole step)."""
    values = trajectory_clearances(model, traj, first_step, last_step)
    return float(min(values)) if values else math.nan
