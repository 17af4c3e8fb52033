"""Metrics per phase of a run (standing, initiation, change, steady, stopping).

Each phase ``[start_s, end_s]`` of ``control.modes.Phase`` gets its duration, steps,
eq. 25's absolute motor work and COT over the hip's advance, the peak |torque| per
motor and the mean speed, from the same samples and the same ``metrics.cot`` functions
as a walk's COT, so the phases of a run add up to the run (energy, distance, steps).
A phase that does not advance (standing: less than ``MIN_DISTANCE``) has COT NaN: eq. 25
divides by the distance.

The arrays come from a library ``Trajectory`` (``trajectory_phases``) or from a bag's
states (``phase_metrics``), so ``uvg-ros walk`` and ``uvg-ros analyze`` agree.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from uvg_ros.metrics.cot import energy, motor_power

#: m: a phase whose hip advances less does not walk (a standing phase's drift and
#: sway): its COT, work over a distance that is not one, is NaN.
MIN_DISTANCE = 1e-3


@dataclass(frozen=True)
class PhaseMetrics:
    name: str
    start_s: float
    end_s: float
    steps: int
    target_speed: float     # m/s the mode manager was asked for (0: rest)
    duration_s: float
    distance_m: float       # hip advance over the phase
    mean_speed: float       # distance / duration, m/s
    energy_j: float         # sum over the motors of integral |tau omega| dt (eq. 25)
    cot: float              # energy / (M g distance); NaN where distance <= 0
    peak_torque_nm: tuple   # max |tau| per motor over the phase (MOTOR_NAMES order)

    def to_dict(self) -> dict:
        return asdict(self)


def phase_metrics(t, tau, omega, hip_x, phases, mass: float, gravity: float
                  ) -> list[PhaseMetrics]:
    """Metrics of each closed phase (``end_s`` set) over samples t (N,), tau and omega
    (N, 4) and hip_x (N,), sorted by t. A phase takes the samples with start <= t <= end
    (neighbouring phases share their boundary sample, which the trapezoid weighs zero
    on one side of it, so energies add up exactly when boundaries are sample times)."""
    t = np.asarray(t, float)
    tau, omega, hip_x = np.asarray(tau, float), np.asarray(omega, float), np.asarray(hip_x, float)
    out = []
    for phase in phases:
        if phase.end_s is None:
            continue
        lo = int(np.searchsorted(t, phase.start_s, side="left"))
        hi = int(np.searchsorted(t, phase.end_s, side="right"))
        span = slice(lo, hi)
        work = float(energy(t[span], motor_power(tau[span], omega[span])).sum())
        distance = float(hip_x[hi - 1] - hip_x[lo]) if hi > lo else 0.0
        duration = float(phase.end_s - phase.start_s)
        peaks = np.max(np.abs(tau[span]), axis=0) if hi > lo else np.zeros(tau.shape[1])
        out.append(PhaseMetrics(
            name=phase.name, start_s=float(phase.start_s), end_s=float(phase.end_s),
            steps=int(phase.steps or 0), target_speed=float(phase.target_speed),
            duration_s=duration, distance_m=distance,
            mean_speed=distance / duration if duration > 0 else math.nan,
            energy_j=work,
            cot=work / (mass * gravity * distance) if distance >= MIN_DISTANCE else math.nan,
            peak_torque_nm=tuple(float(p) for p in peaks)))
    return out


def trajectory_phases(model, traj, phases) -> list[PhaseMetrics]:
    """``phase_metrics`` of a simulated ``Trajectory`` (omega as ``BipedModel.actuation``
    maps the rates, as ``metrics.cot.trajectory_cot`` does)."""
    omega = traj.dq @ model.actuation
    return phase_metrics(traj.t, traj.tau, omega, traj.q[:, 0], phases,
                         model.params.total_mass, model.params.gravity)
