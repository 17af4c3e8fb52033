"""What the simulator hands a controller, and what it asks back.

Every controller (UVG, NMPC, TOPT playback, the test stand-ins, and the ROS controller
nodes around them) implements ``Controller``: the simulator calls ``torques(state)`` at
the start of each control period and holds the answer (zero-order hold) until the next.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class State:
    """What a controller sees: time t (s), q and dq (full coordinates, m and rad, per
    ``uvg_ros.model.names``), the stance leg (1 or 2)."""

    t: float
    q: np.ndarray
    dq: np.ndarray
    stance: int


@runtime_checkable
class Controller(Protocol):
    """``period``: control period (s), torques held in between; 0 evaluates the
    controller continuously, inside the integrator. ``torques(state)``: the four motor
    torques (N m, ``MOTOR_NAMES`` order), finite; a controller that cannot act raises
    ``uvg_ros.errors.ControllerError``."""

    period: float

    def torques(self, state: State) -> np.ndarray: ...
