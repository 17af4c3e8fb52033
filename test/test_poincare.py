"""Newton on the step map (``gait.poincare.find_gait``) when no trial step can improve:
started at its own answer it returns it; started elsewhere it says it stalled.

A converged fixed point's residual is at the integrator's rounding floor (~1e-14), where
a Newton step may no longer decrease it; this happened to the benchmark's workers, which
start each walk's passive gait from the scan's fixed point. The test forces that case:
every trial evaluation of the map fails, so only the starting residual decides."""

from __future__ import annotations

import math

import numpy as np
import pytest
from physics_support import compass_model

from uvg_ros.gait import poincare
from uvg_ros.gait.passive import find_passive_gait

SLOPE = math.radians(-3.0)


@pytest.fixture(scope="module")
def gait():
    return find_passive_gait(compass_model(), SLOPE)


def _trials_fail(monkeypatch, start):
    """Every map evaluation but those at ``start`` and at its finite-difference
    neighbours (one coordinate moved by map_jacobian's eps) fails: Newton's trial
    steps."""
    real = poincare._map_or_raise
    start = np.asarray(start, float).copy()

    def jacobian_only(model, slope, z, controller, config):
        moved = np.flatnonzero(z - start)
        if len(moved) > 1 or (len(moved) == 1 and abs(z[moved[0]] - start[moved[0]] - 1e-6)
                               > 1e-12):
            raise poincare.GaitNotFound("trial step fails (test)")
        return real(model, slope, z, controller, config)

    monkeypatch.setattr(poincare, "_map_or_raise", jacobian_only)


def test_a_guess_that_is_the_fixed_point_is_returned(gait, monkeypatch):
    _trials_fail(monkeypatch, np.where(gait.model.section_mask, gait.z, 0.0))
    again = poincare.find_gait(gait.model, SLOPE, gait.z)
    assert again.z == pytest.approx(gait.z, abs=0) and again.iterations == 0
    assert again.residual < 1e-9
    # the eigenvalues are those of the map's Jacobian at that point
    assert np.sort(np.abs(again.eigenvalues)) == pytest.approx(
        np.sort(np.abs(gait.eigenvalues)), abs=1e-6)


def test_a_guess_off_the_fixed_point_stalls(gait, monkeypatch):
    off = np.where(gait.model.section_mask, gait.z + 1e-3, 0.0)
    _trials_fail(monkeypatch, off)
    with pytest.raises(poincare.GaitNotFound, match="Newton stalled"):
        poincare.find_gait(gait.model, SLOPE, off)
