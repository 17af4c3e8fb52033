"""Cost of transport (paper eq. 25) and per-step energetics.

    COT = sum_i integral |u_i omega_i| dt / (M g (x_h(t_f) - x_h(t_0)))

over the four motors (``MOTOR_NAMES``), with ``omega_i`` the relative joint
velocity the motor acts on (``BipedModel.joint_rates``: hip motors on femur minus
torso, knee motors on knee flexion) and M the biped's total mass. Evaluated over
whole steps (heelstrike to heelstrike). The same functions serve the library walk,
the COT monitor node and the offline bag analysis, so their figures agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def motor_power(tau: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Absolute mechanical power per motor (W): |tau_i omega_i|, shapes (N, 4)."""
    return np.abs(np.asarray(tau, float) * np.asarray(omega, float))


def summed_power(tau, omega):
    """Total absolute power |tau . omega| (W) over the last axis, added motor by motor in
    order: one sample and a batch of them (shape (N, 4)) give the same bits (np.sum's
    order is numpy's to choose)."""
    power = motor_power(tau, omega)
    total = power[..., 0]
    for i in range(1, power.shape[-1]):
        total = total + power[..., i]
    return total


def energy(t: np.ndarray, power: np.ndarray) -> np.ndarray:
    """Energy per motor (J) by the trapezoid rule over samples t (N,), power (N, 4); zero
    for fewer than two samples."""
    return np.trapezoid(np.asarray(power, float), np.asarray(t, float), axis=0)


@dataclass
class CotAccumulator:
    """Online COT: feed samples (t, tau, omega, x_h) and heelstrikes; COT per step and
    cumulative over whole steps. ``mass`` kg, ``gravity`` m/s^2."""

    mass: float
    gravity: float
    _last: tuple | None = None
    _step_energy: float = 0.0
    _step_x0: float | None = None
    total_energy: float = 0.0
    total_distance: float = 0.0
    steps: int = 0

    def add_sample(self, t: float, tau, omega, hip_x: float):
        self.add_power(t, float(summed_power(tau, omega)), hip_x)

    def add_power(self, t: float, power: float, hip_x: float):
        """``add_sample`` of a sample whose ``summed_power`` is ``power``."""
        if self._last is not None:
            t_prev, p_prev = self._last
            self._step_energy += 0.5 * (power + p_prev) * (t - t_prev)
        self._last = (t, power)
        if self._step_x0 is None:
            self._step_x0 = hip_x

    def add_powers(self, t: np.ndarray, power: np.ndarray, hip_x: float):
        """``add_power`` of each sample in order (times ``t`` s, powers ``power`` W), the
        same to the bit: the same trapezoids, summed one after another (np.add.accumulate,
        never pairwise). ``hip_x``: the first sample's hip position."""
        if not len(t):
            return
        if self._step_x0 is None:
            self._step_x0 = hip_x
        if self._last is None:
            self._last = (float(t[0]), float(power[0]))
            t, power = t[1:], power[1:]
        if not len(t):
            return
        t_prev = np.concatenate(([self._last[0]], t[:-1]))
        p_prev = np.concatenate(([self._last[1]], power[:-1]))
        pieces = 0.5 * (power + p_prev) * (t - t_prev)
        self._step_energy = float(np.add.accumulate(
            np.concatenate(([self._step_energy], pieces)))[-1])
        self._last = (float(t[-1]), float(power[-1]))

    def heelstrike(self, hip_x: float) -> tuple[float, float, float]:
        """Close a step at hip position ``hip_x`` (m); returns (step COT, step energy J,
        step distance m). Counting starts at the first sample (a run starts at a
        heelstrike)."""
        if self._step_x0 is None:
            self._step_x0 = hip_x
        distance = hip_x - self._step_x0
        step_energy = self._step_energy
        self._step_energy, self._step_x0 = 0.0, hip_x
        self.steps += 1
        self.total_energy += step_energy
        self.total_distance += distance
        return self.cot(step_energy, distance), step_energy, distance

    def cot(self, energy_j: float, distance: float) -> float:
        if distance <= 0:
            return float("nan")
        return energy_j / (self.mass * self.gravity * distance)

    @property
    def cumulative_cot(self) -> float:
        return self.cot(self.total_energy, self.total_distance)


def trajectory_cot(model, traj, first_step: int = 0, last_step: int | None = None) -> dict:
    """COT (eq. 25) of a simulated trajectory over whole steps ``first_step`` ..
    ``last_step`` (indices into traj.steps heelstrikes; step 0 = the run's start).

    Returns {cot, energy_j, distance_m, duration_s, per_motor_energy_j}.
    """
    events = [traj.t[0]] + [e.time for e in traj.steps]
    last_step = len(traj.steps) if last_step is None else last_step
    t0, t1 = events[first_step], events[last_step]
    mask = (traj.t >= t0) & (traj.t <= t1)
    t, q, dq, tau = traj.t[mask], traj.q[mask], traj.dq[mask], traj.tau[mask]
    omega = dq @ model.actuation
    per_motor = energy(t, motor_power(tau, omega))
    # The first and last samples are the run's start and the heelstrikes' own states
    # (the simulator records each event's state at its time).
    distance = q[-1, 0] - q[0, 0]
    mass, g = model.params.total_mass, model.params.gravity
    total = float(per_motor.sum())
    return {"cot": total / (mass * g * distance) if distance > 0 else float("nan"),
            "energy_j": total, "distance_m": float(distance), "duration_s": float(t1 - t0),
            "per_motor_energy_j": per_motor.tolist()}
