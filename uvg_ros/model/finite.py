"""A fast finiteness check for the short float vectors of the per-period path."""

from __future__ import annotations

import math

import numpy as np


def all_finite(x: np.ndarray) -> bool:
    """Whether every value of the 1-D float array ``x`` is finite.

    One dot product: a NaN or an infinity anywhere makes ``x . x`` non-finite, and it
    costs a quarter of ``np.isfinite(x).all()`` on the few values of a state or a
    command (0.27 against 0.93 us here), which the control loop checks several times
    a period. Finite values large enough to overflow the sum (above ~1e154; NumPy warns
    of the overflow) get the elementwise check, so the answer is always the elementwise
    one."""
    return math.isfinite(x.dot(x)) or bool(np.isfinite(x).all())
