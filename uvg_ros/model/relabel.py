"""Leg relabelling W (legs 1 and 2 exchange names), on every representation.

After a heelstrike the new stance leg is renamed leg 1 (Poincare map, TOPT, NMPC
reference) or the stance flag switches (simulator); either way the same exchange of
leg 1's and leg 2's entries, here once for full coordinates, minimal states and motors.
Each map is its own inverse.
"""

from __future__ import annotations

import numpy as np

#: Motor order after the exchange: [leg2_hip, leg2_knee, leg1_hip, leg1_knee].
MOTOR_SWAP = np.array([2, 3, 0, 1])


def _joint_swap(n_angles: int) -> np.ndarray:
    perm = np.arange(n_angles)
    perm[:4] = MOTOR_SWAP  # the four leg joints; a torso angle stays in place
    return np.eye(n_angles)[perm]


def full(n: int) -> np.ndarray:
    """W (n x n) on q or dq: [x_h, y_h, legs, (torso)] with the legs exchanged."""
    return np.block([[np.eye(2), np.zeros((2, n - 2))],
                     [np.zeros((n - 2, 2)), _joint_swap(n - 2)]])


def minimal(n_angles: int) -> np.ndarray:
    """W (2 n_angles square) on a minimal state z = [angles, rates]."""
    return np.kron(np.eye(2), _joint_swap(n_angles))


def motors(tau) -> np.ndarray:
    """The four motor torques (MOTOR_NAMES order) with the legs exchanged."""
    return np.asarray(tau)[..., MOTOR_SWAP]
