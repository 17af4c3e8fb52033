"""A controller as a robot runs it: its state from sensors through the estimator, its
torques through motors with limits and a lag. Both wrap any ``Controller`` (UVG, NMPC)
unchanged, so a disturbed walk and the nominal one run the same control law.

* ``Sensed``: at each period the true state becomes a ``SensorReading``
  (``estimation.sensors``) and the ``StateEstimator``'s estimate is what the controller
  sees (stance leg included). The controller acts at the current time on that estimate,
  however old its reading (a delay is a stale state, as on the robot).
* ``Motors``: the command saturates at ``torque_limit`` (N m, each motor) and reaches the
  joint through a first-order lag of time constant ``lag_s``, exact over each held
  period: tau <- tau + (1 - exp(-dt / lag)) (command - tau). The simulator holds the
  lag's value over the period (zero-order hold, as it holds any controller's torques).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvg_ros.errors import UvgError
from uvg_ros.estimation.estimator import EstimatorSettings, StateEstimate, StateEstimator
from uvg_ros.estimation.sensors import Sensors, SensorSettings
from uvg_ros.sim.controller import Controller, State


class Sensed:
    """``inner`` fed the estimate of the state instead of the state itself."""

    def __init__(self, inner: Controller, model, sensors: SensorSettings,
                 estimator: EstimatorSettings | None = None, stance: int = 1,
                 x0: float = 0.0):
        self.inner, self.period = inner, inner.period
        self.sensors = Sensors(model, sensors)
        self.estimator = StateEstimator(model, sensors, estimator, stance=stance, x0=x0)
        self.last: StateEstimate | None = None

    def torques(self, state: State) -> np.ndarray:
        reading = self.sensors.read(state.t, state.q, state.dq, state.stance)
        self.last = seen = self.estimator.update(reading)
        return self.inner.torques(State(state.t, seen.q, seen.dq, seen.stance))


@dataclass(frozen=True)
class MotorSettings:
    torque_limit: float = math.inf
    lag_s: float = 0.0

    def check(self) -> MotorSettings:
        if not self.torque_limit > 0:
            raise UvgError(f"motor torque_limit must be > 0 N m (got {self.torque_limit})")
        if not (math.isfinite(self.lag_s) and self.lag_s >= 0):
            raise UvgError(f"motor lag_s must be a time constant >= 0 s (got {self.lag_s})")
        return self


class Motors:
    """``inner``'s torques through saturating, lagging motors."""

    def __init__(self, inner: Controller, settings: MotorSettings):
        self.inner, self.period = inner, inner.period
        self.settings = settings.check()
        if settings.lag_s > 0 and not self.period > 0:
            raise UvgError("a motor lag needs a controller with a control period > 0")
        self._tau: np.ndarray | None = None

    def torques(self, state: State) -> np.ndarray:
        limit = self.settings.torque_limit
        command = np.clip(np.asarray(self.inner.torques(state), float), -limit, limit)
        if self.settings.lag_s == 0 or self._tau is None:
            # the motors start at the first command: a walk starts on its cycle, torques on
            self._tau = command
        else:
            alpha = 1.0 - math.exp(-self.period / self.settings.lag_s)
            self._tau = self._tau + alpha * (command - self._tau)
        return self._tau.copy()
