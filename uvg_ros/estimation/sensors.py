"""The sensors of the biped, modelled from the simulator's true state.

What a physical biped of this design measures (and nothing more):

* an encoder on each motor joint: the relative angle the motor turns (hip motors
  femur minus torso, knee motors the knee flexion: ``BipedModel.actuation``'s B^T q),
  quantised to ``encoder_counts`` per revolution, and the drive's rate estimate;
* an IMU on the torso: its pitch (the orientation the IMU's own fusion reports) and
  its gyro rate, the gyro with a constant ``gyro_bias``;
* a contact switch under each foot.

Noise is white and Gaussian with the given standard deviations, drawn from one seeded
generator, so a trial is repeatable; ``delay_periods`` holds each reading back by whole
control periods, as a bus between the sensors and the controller does. All zeros: the
true state's own figures, without delay.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from uvg_ros.errors import UvgError
from uvg_ros.model.names import TORSO


@dataclass(frozen=True)
class SensorSettings:
    """Standard deviations in rad and rad/s; ``encoder_counts`` per revolution (0:
    not quantised); ``delay_periods`` whole control periods; ``seed`` for the noise."""

    encoder_counts: int = 0
    joint_angle_noise: float = 0.0
    joint_rate_noise: float = 0.0
    imu_angle_noise: float = 0.0
    gyro_noise: float = 0.0
    gyro_bias: float = 0.0
    delay_periods: int = 0
    seed: int = 0

    def check(self) -> SensorSettings:
        for name in ("joint_angle_noise", "joint_rate_noise", "imu_angle_noise",
                     "gyro_noise"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise UvgError(f"sensor {name} must be a standard deviation >= 0 "
                               f"(got {value})")
        if not math.isfinite(self.gyro_bias):
            raise UvgError(f"sensor gyro_bias must be finite (got {self.gyro_bias})")
        if self.encoder_counts < 0 or self.delay_periods < 0:
            raise UvgError(f"encoder_counts and delay_periods must be >= 0 (got "
                           f"{self.encoder_counts}, {self.delay_periods})")
        return self

    @property
    def encoder_step(self) -> float:
        """One encoder count, rad (0: not quantised)."""
        return 2 * math.pi / self.encoder_counts if self.encoder_counts else 0.0


@dataclass(frozen=True)
class SensorReading:
    """One sample of every sensor, at sim time ``t`` (s): joint angles and rates in
    ``MOTOR_NAMES`` order, the torso's IMU pitch and gyro rate, and per foot whether its
    switch is closed (leg 1, leg 2)."""

    t: float
    joint_angles: np.ndarray
    joint_rates: np.ndarray
    imu_pitch: float
    gyro_rate: float
    contact: tuple[bool, bool]


def ideal_reading(model, t: float, q, dq, stance: int) -> SensorReading:
    """What perfect sensors read at the true state: the stance foot's switch closed
    (the simulator's single stance; the impact swaps the stance foot in one instant)."""
    B = model.actuation
    return SensorReading(t, B.T @ np.asarray(q, float), B.T @ np.asarray(dq, float),
                         float(q[TORSO]), float(dq[TORSO]), (stance == 1, stance == 2))


class Sensors:
    """Readings of the true state as the settings make them, one per control period."""

    def __init__(self, model, settings: SensorSettings | None = None):
        self.model = model
        self.settings = (settings or SensorSettings()).check()
        self._rng = np.random.default_rng(self.settings.seed)
        self._queue: deque[SensorReading] = deque()

    def read(self, t: float, q, dq, stance: int) -> SensorReading:
        """The reading the controller sees at ``t``: the true state's, with noise, bias
        and quantisation, ``delay_periods`` readings old (the first one until the
        queue fills, as a bus delivers nothing newer)."""
        s, rng = self.settings, self._rng
        true = ideal_reading(self.model, t, q, dq, stance)
        angles = true.joint_angles + s.joint_angle_noise * rng.standard_normal(4)
        if s.encoder_step:
            angles = np.round(angles / s.encoder_step) * s.encoder_step
        reading = SensorReading(
            t, angles, true.joint_rates + s.joint_rate_noise * rng.standard_normal(4),
            true.imu_pitch + s.imu_angle_noise * rng.standard_normal(),
            true.gyro_rate + s.gyro_bias + s.gyro_noise * rng.standard_normal(),
            true.contact)
        self._queue.append(reading)
        while len(self._queue) > s.delay_periods + 1:
            self._queue.popleft()
        return self._queue[0]
