"""JSON-safe copies of results: NumPy scalars and arrays become Python numbers and
lists, NaN and infinities become null (``json.dumps(..., allow_nan=False)`` holds)."""

from __future__ import annotations

import math

import numpy as np


def plain(value, skip_private: bool = False):
    """The JSON-safe copy; ``skip_private`` drops dict keys starting with "_"."""
    if isinstance(value, dict):
        return {k: plain(v, skip_private) for k, v in value.items()
                if not (skip_private and str(k).startswith("_"))}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [plain(v, skip_private) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value
