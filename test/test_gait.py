"""Passive gaits: the compass gait of the literature, the fixed point's invariance and
stability, the energy balance of a periodic gait, and the kneed design's gait.

Gait searches run with an empty seed cache of their own (``empty_seed_cache``) and the
tests of the search with the seeds disabled: seeds may shorten a search, never decide
whether it succeeds."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from physics_support import BIPED_YAML, COMPASS_GUESS, COMPASS_SLOPE, compass_model

from uvg_ros.gait import passive
from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.poincare import find_gait, settle, step_map
from uvg_ros.model import params as params_mod


@pytest.fixture(scope="module")
def compass_gait():
    return find_gait(compass_model(), COMPASS_SLOPE, COMPASS_GUESS)


def test_fixed_point_maps_to_itself(compass_gait):
    model = compass_model()
    out = step_map(model, COMPASS_SLOPE, compass_gait.z)
    assert out.failure is None
    mask = model.section_mask
    # Newton stops at 1e-10 and the map is integrated at rtol 1e-11: 1e-8 has margin
    assert np.max(np.abs(out.z_next - compass_gait.z)[mask]) < 1e-8
    assert out.step_length == pytest.approx(compass_gait.step_length, abs=1e-8)


def test_compass_gait_is_stable(compass_gait):
    magnitudes = np.abs(compass_gait.eigenvalues)
    assert compass_gait.stable and magnitudes.max() < 1.0
    # well inside the unit circle, not marginal: the literature's gait is robustly stable
    assert magnitudes.max() < 0.8


def test_compass_gait_agrees_with_the_literature(compass_gait):
    z = compass_gait.z
    # Heelstrike with both feet on level-in-the-ground-frame ground: the legs are
    # symmetric about the ground normal (an exact property of the fixed point).
    assert z[0] == pytest.approx(-z[2], abs=1e-9)
    # Goswami et al. (1996) give the half inter-leg angle at 3 deg to two figures, 0.27
    # rad: half a unit in the last figure is 0.005 rad (2 %).
    assert z[0] == pytest.approx(0.27, abs=0.005)
    # so the step length is 2 sin(0.27) = 0.534 m to the same 2 % (a point-foot step is
    # the chord between the feet)
    assert compass_gait.step_length == pytest.approx(2 * math.sin(0.27), rel=0.02)
    assert compass_gait.step_length == pytest.approx(2 * math.sin(z[0]), rel=1e-9)
    # No literature figure for the period is pinned here; speed must be hip advance
    # over period, and a point-foot periodic gait's hip advances one step length.
    assert compass_gait.speed == pytest.approx(
        compass_gait.step_length / compass_gait.step_period, rel=1e-9)


def test_periodic_gait_loses_at_impact_what_the_slope_gives(compass_gait):
    """Over one period the kinetic energy returns to its value, so the impact loss
    equals the potential energy released by descending one step: m g sin|a| L_step."""
    p = compass_model().params
    released = p.total_mass * p.gravity * math.sin(-COMPASS_SLOPE) * compass_gait.step_length
    # both sides come from integrations at rtol 1e-11 and a 1e-10 fixed point
    assert compass_gait.energy_loss == pytest.approx(released, rel=1e-6)


def test_perturbed_walker_settles_back(compass_gait):
    """Stability seen directly: a perturbed walker returns to the gait, at about the
    leading eigenvalue's rate per step (0.58; 0.58^11 = 0.0025)."""
    model, z_star = compass_model(), compass_gait.z
    perturbed = z_star + np.array([0.005, 0, -0.005, 0, 0.01, 0, -0.01, 0])
    z1, _ = settle(model, COMPASS_SLOPE, perturbed, steps=1)  # past the first transient
    z12, _ = settle(model, COMPASS_SLOPE, z1, steps=11)
    start, end = np.abs(z1 - z_star).max(), np.abs(z12 - z_star).max()
    # 0.05 leaves room for the oscillating (complex) pair's phase in the max norm; a
    # marginal or unstable gait would stay at ~1
    assert end < 0.05 * start


def test_heuristics_find_the_compass_gait_with_the_seeds_disabled(compass_gait,
                                                                   empty_seed_cache,
                                                                   monkeypatch):
    """Neither the literature seed nor a seed cache: the staged heelstrikes and Newton
    alone find the literature's gait (the one Newton finds from COMPASS_GUESS)."""
    model = compass_model()
    seed = next(passive.seed_states(model, COMPASS_SLOPE))  # the literature's, scaled
    starts = []

    def recording_find_gait(model, slope, z_guess, *args, **kwargs):
        starts.append(np.array(z_guess, float))
        return find_gait(model, slope, z_guess, *args, **kwargs)

    monkeypatch.setattr(passive, "find_gait", recording_find_gait)
    gait = find_passive_gait(model, COMPASS_SLOPE, seeds=False)
    # both are Newton fixed points at 1e-10 of the same map: 1e-7 has margin
    np.testing.assert_allclose(gait.z, compass_gait.z, atol=1e-7)
    # Newton started from heuristic states only, never from the seed itself
    assert starts and not any(np.allclose(z, seed, rtol=0, atol=1e-12) for z in starts)
    assert not empty_seed_cache.exists()  # with the seeds off nothing is stored either


def test_a_stored_seed_is_re_verified_not_returned(compass_gait, empty_seed_cache):
    """The first search stores its gait as a seed; a seed that is no fixed point (the
    gait's rates times five: the stance foot lifts at once) makes Newton fail and the
    search runs again to the same gait."""
    model = compass_model()
    first = find_passive_gait(model, COMPASS_SLOPE)
    seeds = json.loads(empty_seed_cache.read_text())
    assert list(seeds.values()) == [first.z.tolist()]
    n = model.n_angles
    wrong = np.concatenate([first.z[:n], 5 * first.z[n:]]).tolist()
    empty_seed_cache.write_text(json.dumps({key: wrong for key in seeds}))
    again = find_passive_gait(model, COMPASS_SLOPE)
    np.testing.assert_allclose(again.z, compass_gait.z, atol=1e-7)
    assert json.loads(empty_seed_cache.read_text()) == {key: again.z.tolist() for key in seeds}


@pytest.mark.slow
def test_biped_passive_reference_walks_stably_at_minus_0_6_deg(empty_seed_cache):
    model = passive_model(params_mod.load(BIPED_YAML))
    gait = find_passive_gait(model, math.radians(-0.6), seeds=False)
    assert np.max(np.abs(gait.eigenvalues)) < 1.0
    out = step_map(model, gait.slope, gait.z)
    assert out.failure is None
    assert np.max(np.abs(out.z_next - gait.z)[model.section_mask]) < 1e-8
