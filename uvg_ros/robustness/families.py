"""The disturbance families and what one trial of each does.

A trial walks ``SETTLE_STEPS`` steps on the controller's cycle, then the disturbance
acts, then ``AFTER_STEPS`` steps follow; it *survives* when nothing fails and the last
step is back within ``SPEED_TOLERANCE`` of the cycle's speed (``trial.judge``).

* ``push_forward``, ``push_backward``, ``push_up``: an impulse at the hip (N s) at a
  uniformly random phase (10-90 %) of the step after settling (``model.push``).
* ``model_error``: every body's mass, inertia, COM distance and length scaled by its
  own factor, uniform in [1 - m, 1 + m]; the controller believes that design (UVG's law
  and its passive gait, NMPC's prediction model), the simulator keeps the true one.
* ``sensing``: the controller sees the estimator's state from sensors whose noise is m
  times ``BASE_SENSORS`` (encoders, IMU, gyro, with a gyro bias of m x 0.01 rad/s and a
  delay of one period from m >= 4 on).
* ``terrain``: every footfall after settling on a level patch of its own height,
  uniform in [-m, m] mm (``sim.terrain``: patches meet halfway between footfalls; a foot
  below a patch's top at its edge trips).
* ``torque_limit``: the motors saturate at m times the largest torque the controller
  uses on its undisturbed walk (deterministic: one trial).
* ``motor_lag``: a first-order motor lag of m ms (deterministic: one trial).

Persistent families (model error, sensing, motors) act from the start; the steps
"after" are then counted from the end of settling, as for a push.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvg_ros.errors import UvgError
from uvg_ros.estimation.sensors import SensorSettings
from uvg_ros.model.perturb import BODIES, HAS

SETTLE_STEPS = 3
AFTER_STEPS = 20
SPEED_TOLERANCE = 0.05

#: Sensing at magnitude 1 (the profile of test_estimation: a good hobby-grade robot).
BASE_SENSORS = SensorSettings(encoder_counts=16384, joint_angle_noise=1e-4,
                              joint_rate_noise=0.05, imu_angle_noise=2e-3, gyro_noise=0.02)


@dataclass(frozen=True)
class Family:
    name: str
    unit: str
    magnitudes: tuple
    seeded: bool  # random trials (else one deterministic trial per magnitude)
    quick: tuple  # the --quick grid


FAMILIES = {f.name: f for f in (
    Family("push_forward", "N s", (0.5, 1.0, 2.0, 3.0, 4.0), True, (1.0, 4.0)),
    Family("push_backward", "N s", (0.5, 1.0, 2.0, 3.0, 4.0), True, (1.0, 4.0)),
    Family("push_up", "N s", (2.0, 4.0, 8.0, 16.0, 32.0), True, (4.0,)),
    Family("model_error", "relative", (0.02, 0.05, 0.1, 0.2), True, (0.05,)),
    Family("sensing", "x base noise", (1.0, 2.0, 4.0, 8.0), True, (2.0,)),
    Family("terrain", "mm", (0.25, 0.5, 1.0, 2.0), True, (0.5,)),
    Family("torque_limit", "x nominal peak", (0.8, 0.6, 0.4, 0.2), False, (0.4,)),
    Family("motor_lag", "ms", (1.0, 2.0, 5.0, 10.0), False, (5.0,)),
)}
PUSH_DIRECTIONS = {"push_forward": (1.0, 0.0), "push_backward": (-1.0, 0.0),
                   "push_up": (0.0, 1.0)}


def family(name: str) -> Family:
    if name not in FAMILIES:
        raise UvgError(f"unknown disturbance family {name!r}: one of "
                       f"{', '.join(FAMILIES)}")
    return FAMILIES[name]


@dataclass(frozen=True)
class Disturbance:
    """What one trial does: a push (time after settling as a step fraction, impulse),
    model factors, sensors, motor limit fraction and lag (s). Empty: the nominal walk."""

    push_phase: float = 0.0
    push: tuple = (0.0, 0.0)
    model_factors: tuple = ()  # (("femur.mass", 1.03), ...)
    sensors: SensorSettings | None = None
    torque_fraction: float = math.inf
    lag_s: float = 0.0
    terrain_mm: float = 0.0
    terrain_seed: int = 0


def disturbance(name: str, magnitude: float, seed: int) -> Disturbance:
    """The disturbance of ``name`` at ``magnitude`` for trial ``seed`` (repeatable)."""
    family(name)
    if not (math.isfinite(magnitude) and magnitude >= 0):
        raise UvgError(f"{name}: a magnitude must be a number >= 0 (got {magnitude})")
    rng = np.random.default_rng([seed, sorted(FAMILIES).index(name)])
    if name in PUSH_DIRECTIONS:
        direction = np.asarray(PUSH_DIRECTIONS[name])
        return Disturbance(push_phase=float(rng.uniform(0.1, 0.9)),
                           push=tuple(float(v) for v in magnitude * direction))
    if name == "model_error":
        keys = [f"{b}.{q}" for b in BODIES for q in HAS[b]]
        factors = rng.uniform(1 - magnitude, 1 + magnitude, len(keys))
        return Disturbance(model_factors=tuple(zip(keys, (float(f) for f in factors),
                                                   strict=True)))
    if name == "sensing":
        b, m = BASE_SENSORS, magnitude
        return Disturbance(sensors=SensorSettings(
            encoder_counts=max(1, int(b.encoder_counts / m)) if m > 0 else 0,
            joint_angle_noise=m * b.joint_angle_noise, joint_rate_noise=m * b.joint_rate_noise,
            imu_angle_noise=m * b.imu_angle_noise, gyro_noise=m * b.gyro_noise,
            gyro_bias=0.01 * m, delay_periods=1 if m >= 4 else 0, seed=seed))
    if name == "terrain":
        return Disturbance(terrain_mm=float(magnitude), terrain_seed=int(rng.integers(2**31)))
    if name == "torque_limit":
        return Disturbance(torque_fraction=float(magnitude) if magnitude > 0 else math.inf)
    return Disturbance(lag_s=magnitude * 1e-3)  # motor_lag
