"""The full state from the sensors: Kalman filters on the joints and the torso, the
stance foot from the contact switches, the hip from the stance foot's rolling contact.

Why this design. The controllers need the minimal state z = (joint angles, rates), the
stance leg and, for the records, the hip. The encoders give the four relative angles
directly and the IMU the one absolute angle (torso pitch), so the configuration is
observed at every period without integration; what noise leaves to estimate is the
rates and the gyro's bias. So:

* per motor joint a two-state filter (angle, rate) on a constant-acceleration-noise
  model, measuring the encoder angle (its noise and, when quantised, a count's
  uniform variance step^2/12) and the drive's rate;
* for the torso a three-state filter (pitch, rate, gyro bias) measuring the IMU pitch
  and the gyro (rate + bias): the bias is observable because the pitch's change tells
  the true rate;
* the femur's absolute angle is its encoder plus the torso pitch (B^T q inverted);
* the stance leg is the foot whose switch closed last; at that instant the impact has
  changed the rates in one step, so the rate variances are reset (the filter takes the
  new rates from the measurements instead of smoothing across the jump) and the new
  stance foot's contact point is fixed from the estimated configuration, so the hip's
  x follows the feet as the simulator's does.

With noiseless sensors (all standard deviations 0) the measurement variances are a
floor of ``EXACT_VARIANCE``, the gains are one to within it and the estimate is the
true state: the filters add no error of their own. An estimate's standard deviation is
``sqrt`` of the filter's covariance (``StateEstimate.std``), the bound the tests hold
the error to under noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvg_ros.errors import UvgError
from uvg_ros.estimation.sensors import SensorReading, SensorSettings
from uvg_ros.model.names import TORSO, leg_joints

#: Variance (rad^2, rad^2/s^2) given to a measurement without noise: small enough that
#: the estimate equals the measurement to 1e-9, large enough to keep the filter's
#: innovation covariance invertible.
EXACT_VARIANCE = 1e-18
#: Rate variance (rad^2/s^2) after an impact: far beyond any rate jump of the gait.
IMPACT_RATE_VARIANCE = 1e4


@dataclass(frozen=True)
class EstimatorSettings:
    """``joint_accel`` and ``torso_accel``: the white acceleration noise (rad/s^2 per
    period) the filters assume, of the order of the gait's accelerations; ``bias_walk``
    the gyro bias's random walk (rad/s per sqrt(s)); ``bias_std`` the initial bias
    uncertainty (rad/s)."""

    joint_accel: float = 200.0
    torso_accel: float = 50.0
    bias_walk: float = 1e-3
    bias_std: float = 0.1

    def check(self) -> EstimatorSettings:
        for name in ("joint_accel", "torso_accel", "bias_walk", "bias_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise UvgError(f"estimator {name} must be >= 0 (got {value})")
        return self


@dataclass(frozen=True)
class StateEstimate:
    t: float
    q: np.ndarray
    dq: np.ndarray
    stance: int
    gyro_bias: float
    std: dict


def _process_noise(dt: float, accel: float) -> np.ndarray:
    """Q of (angle, rate) under white acceleration noise whose rate change over one
    period ``dt`` has std ``accel * dt`` (the continuous model, full rank: a piecewise-
    constant acceleration would tie the rate to the angle, and an exact angle would then
    leave the rate measurement nothing to say)."""
    q = accel * accel * dt
    return q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])


def _scalar_update(x, P, h, value, variance):
    """Kalman update of (x, P) by one measurement ``value`` = h.x + noise of
    ``variance``, in Joseph's form (P stays symmetric positive semi-definite)."""
    Ph = P @ h
    K = Ph / (h @ Ph + variance)
    A = np.eye(len(x)) - np.outer(K, h)
    return x + K * (value - h @ x), A @ P @ A.T + variance * np.outer(K, K)


def _component_update(x, P, row, values, variance):
    """``_scalar_update`` of every joint's filter at once by a measurement of its state
    component ``row``: x (J, 2), P (J, 2, 2), values (J,)."""
    Ph = P[:, :, row]
    K = Ph / (Ph[:, row] + variance)[:, None]
    A = np.broadcast_to(np.eye(2), P.shape).copy()
    A[:, :, row] -= K
    P = np.einsum("jab,jbc,jdc->jad", A, P, A) + variance * np.einsum("ja,jb->jab", K, K)
    return x + K * (values - x[:, row])[:, None], P


class StateEstimator:
    """Feed one ``SensorReading`` per control period (``update``); the estimate of the
    full state. ``x0`` is the first stance foot's contact x (m), ``stance`` its leg."""

    def __init__(self, model, sensors: SensorSettings | None = None,
                 settings: EstimatorSettings | None = None, stance: int = 1,
                 x0: float = 0.0):
        self.model = model
        self.settings = (settings or EstimatorSettings()).check()
        s = (sensors or SensorSettings()).check()
        quantisation = s.encoder_step ** 2 / 12
        self._r_joint = np.diag([max(s.joint_angle_noise ** 2 + quantisation, EXACT_VARIANCE),
                                 max(s.joint_rate_noise ** 2, EXACT_VARIANCE)])
        self._r_torso = np.diag([max(s.imu_angle_noise ** 2, EXACT_VARIANCE),
                                 max(s.gyro_noise ** 2, EXACT_VARIANCE)])
        self.stance, self.x0 = stance, x0
        self._t: float | None = None
        self._joints = np.zeros((4, 2))      # per motor joint: angle, rate
        self._p_joints = np.zeros((4, 2, 2))
        self._torso = np.zeros(3)            # pitch, rate, gyro bias
        self._p_torso = np.zeros((3, 3))

    def update(self, reading: SensorReading) -> StateEstimate:
        if self._t is None:
            self._start(reading)
        else:
            dt = reading.t - self._t
            if dt == 0:
                return self.estimate()  # the same reading again (a bus may resend one)
            if not dt > 0:
                raise UvgError(f"sensor readings must move forward in time (t {reading.t} "
                               f"after {self._t})")
            self._predict(dt)
            new = self._new_stance(reading)
            if new is not None:
                self._impact()
            self._correct(reading)
            if new is not None:
                self._hand_over(new)
        self._t = reading.t
        return self.estimate()

    # ------------------------------------------------------------------ filter steps
    def _start(self, r: SensorReading):
        self._joints[:, 0], self._joints[:, 1] = r.joint_angles, r.joint_rates
        self._p_joints[:] = self._r_joint
        bias_var = self.settings.bias_std ** 2
        self._torso[:] = (r.imu_pitch, r.gyro_rate, 0.0)
        self._p_torso[:] = np.diag([self._r_torso[0, 0], self._r_torso[1, 1] + bias_var,
                                    bias_var])
        closed = [leg for leg, on in zip((1, 2), r.contact, strict=True) if on]
        if closed and self.stance not in closed:
            self.stance = closed[0]

    def _predict(self, dt: float):
        F = np.array([[1.0, dt], [0.0, 1.0]])
        self._joints = self._joints @ F.T
        self._p_joints = F @ self._p_joints @ F.T + _process_noise(dt, self.settings.joint_accel)
        Ft = np.eye(3)
        Ft[0, 1] = dt
        Qt = np.zeros((3, 3))
        Qt[:2, :2] = _process_noise(dt, self.settings.torso_accel)
        Qt[2, 2] = self.settings.bias_walk ** 2 * dt
        self._torso = Ft @ self._torso
        self._p_torso = Ft @ self._p_torso @ Ft.T + Qt

    def _correct(self, r: SensorReading):
        # One scalar update per measurement (their noises are independent): no matrix
        # inverse, which the rank-one process noise and a floor variance would make
        # ill-conditioned.
        for row, values in ((0, r.joint_angles), (1, r.joint_rates)):
            self._joints, self._p_joints = _component_update(
                self._joints, self._p_joints, row, np.asarray(values, float),
                self._r_joint[row, row])
        for h, value, var in ((np.array([1.0, 0.0, 0.0]), r.imu_pitch, self._r_torso[0, 0]),
                              (np.array([0.0, 1.0, 1.0]), r.gyro_rate, self._r_torso[1, 1])):
            self._torso, self._p_torso = _scalar_update(self._torso, self._p_torso, h,
                                                        value, var)

    def _new_stance(self, r: SensorReading) -> int | None:
        """The other leg if its switch is closed (the impact's new stance foot), else
        None: the stance foot stays."""
        new = [leg for leg, on in zip((1, 2), r.contact, strict=True)
               if on and leg != self.stance]
        return new[0] if new else None

    def _impact(self):
        """The impact changed the rates in one instant: open their variances (not the
        torso's, whose gyro measures the jump itself; opening it would hand part of the
        jump to the bias, which the gyro cannot tell apart)."""
        self._p_joints[:, 1, 1] = IMPACT_RATE_VARIANCE
        self._p_joints[:, 0, 1] = self._p_joints[:, 1, 0] = 0.0

    def _hand_over(self, leg: int):
        """Fix the new stance foot's contact point from the corrected configuration
        (the old stance foot's constraint still places the hip at this instant)."""
        q, _ = self._full_state()
        self.x0 = self.model.contact_x0(q, leg)
        self.stance = leg

    # --------------------------------------------------------------------- results
    def _minimal(self) -> np.ndarray:
        """z = (joint angles, rates) in q[2:] order from the motor joints and torso:
        B^T inverted (femur = hip motor's angle + torso pitch)."""
        pitch, pitch_rate = self._torso[0], self._torso[1]
        angles, rates = np.zeros(5), np.zeros(5)
        for col, leg in enumerate((1, 2)):
            femur, knee = (i - 2 for i in leg_joints(leg))
            angles[femur] = self._joints[2 * col, 0] + pitch
            rates[femur] = self._joints[2 * col, 1] + pitch_rate
            angles[knee], rates[knee] = self._joints[2 * col + 1]
        angles[TORSO - 2], rates[TORSO - 2] = pitch, pitch_rate
        return np.concatenate([angles, rates])

    def _full_state(self):
        return self.model.state_from_reduced(self._minimal(), self.stance, self.x0)

    def estimate(self) -> StateEstimate:
        q, dq = self._full_state()
        std = {"joint_angle": np.sqrt(self._p_joints[:, 0, 0]),
               "joint_rate": np.sqrt(self._p_joints[:, 1, 1]),
               "torso_pitch": math.sqrt(self._p_torso[0, 0]),
               "torso_rate": math.sqrt(self._p_torso[1, 1]),
               "gyro_bias": math.sqrt(self._p_torso[2, 2])}
        return StateEstimate(float(self._t or 0.0), q, dq, self.stance, float(self._torso[2]), std)
