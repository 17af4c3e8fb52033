"""JSON-safe copies of results: NumPy scalars and arrays become Python numbers and
lists, NaN and infinities become null (``json.dumps(..., allow_nan=False)`` holds)."""

from __future__ import annotations

import math

import numpy as np


def plain(value):
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value
