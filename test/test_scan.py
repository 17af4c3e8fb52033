"""The robust slope scan (``gait.slope_scan.scan``) on the compass gait (cheap): a first
gait found anywhere in the window, continuation both ways that stays on its branch, and
each end of the stable range located to the resolution and classified.

Every scan runs with the seeds off (``seeds=False``) and an empty seed cache of its own:
the search alone must find the gait."""

from __future__ import annotations

import math

import numpy as np
import pytest
from physics_support import COMPASS_GUESS, compass_model

from uvg_ros.gait import slope_scan
from uvg_ros.gait.slope_scan import (
    PERIOD_DOUBLING,
    VANISHES,
    WINDOW_END,
    coverage_order,
    scan,
)


def _rad(*degrees):
    return [math.radians(d) for d in degrees]


def _grid(first, last, step):
    count = int(round(abs(last - first) / step)) + 1
    sign = 1.0 if last >= first else -1.0
    return _rad(*(first + sign * i * step for i in range(count)))


def test_coverage_order_visits_every_slope_once_middle_first():
    order = coverage_order(9)
    assert sorted(order) == list(range(9))
    assert order[:3] == [4, 1, 6]
    assert coverage_order(0) == [] and coverage_order(1) == [0]


def test_a_gait_is_found_where_the_first_slopes_tried_have_none(empty_seed_cache):
    """+6 .. -2 deg in 1 deg steps: the slopes the search tries first (the middle, +2,
    then +5, 0, +6, +4, +1 deg) are level or uphill, where no passive gait exists; the
    7th slope tried, -1 deg, has one. A search limited to a few slopes finds nothing."""
    model, slopes = compass_model(), _grid(6, -2, 1)
    limited = scan(model, slopes, start_attempts=3, seeds=False)
    assert not limited.found and limited.stable_range() is None
    result = scan(model, slopes, seeds=False)
    assert result.found
    assert math.degrees(result.start) == pytest.approx(-1.0)
    lower, upper = result.edges
    assert lower.kind == WINDOW_END and math.degrees(lower.stable) == pytest.approx(-2.0)
    # towards level ground the compass gait's step shrinks until the walker fails
    assert upper.kind == VANISHES and upper.failure is not None
    assert -0.5 < math.degrees(upper.stable) < 0.0
    assert abs(math.degrees(upper.beyond - upper.stable)) <= slope_scan.EDGE_RESOLUTION_DEG
    # every uphill slope is reported, none silently dropped
    assert [round(math.degrees(p.slope)) for p in result.points] == list(range(6, -3, -1))
    assert all(p.gait is None and p.reason for p in result.points[:7])


def test_the_period_doubling_end_is_located_to_the_resolution(empty_seed_cache):
    """Steeper than ~4.4 deg the compass gait loses stability through -1 (the period
    doubling of the literature's compass gait); the scan brackets it within 0.01 deg
    between a stable gait and an unstable one."""
    model = compass_model()
    result = scan(model, _grid(-3, -6, 0.5), guess=COMPASS_GUESS, seeds=False)
    lower, upper = result.edges
    assert upper.kind == WINDOW_END and math.degrees(upper.stable) == pytest.approx(-3.0)
    assert lower.kind == PERIOD_DOUBLING
    gap = math.degrees(lower.stable - lower.beyond)
    assert 0 < gap <= slope_scan.EDGE_RESOLUTION_DEG * (1 + 1e-9)
    by_slope = {p.slope: p for p in result.branch}
    inside, outside = by_slope[lower.stable].gait, by_slope[lower.beyond].gait
    assert inside.stable and not outside.stable
    # just past the edge the critical eigenvalue is real, below and near -1
    assert lower.eigenvalue.imag == 0.0
    assert -1.05 < lower.eigenvalue.real < -1.0
    assert -4.6 < math.degrees(lower.stable) < -4.2


def test_a_first_gait_that_is_unstable_still_leads_to_the_stable_range(empty_seed_cache):
    """The scan starts at -5.5 deg, where the gait is unstable (|eig| ~1.9), and finds
    the same stable range's end by continuation as from the stable side."""
    model = compass_model()
    result = scan(model, _grid(-5.5, -3.5, 0.5), start=math.radians(-5.5), seeds=False)
    first = next(p for p in result.points if p.slope == result.start)
    assert math.degrees(result.start) == pytest.approx(-5.5)
    assert not first.gait.stable
    lower, upper = result.edges
    assert lower.kind == PERIOD_DOUBLING and upper.kind == WINDOW_END
    assert -4.6 < math.degrees(lower.stable) < -4.2


def test_continuation_stays_on_its_branch_across_a_coarse_grid(empty_seed_cache):
    """From -1 to -2 deg in one Newton step the compass gait's continuation lands on
    another (unstable, shorter-period) fixed point; in sub-steps of at most
    MAX_STEP_DEG it stays on the stable branch the 0.5 deg grid follows."""
    model = compass_model()
    fine = scan(model, _grid(-1, -2, 0.5), seeds=False)
    coarse = scan(model, _grid(-1, -2, 1.0), seeds=False)
    at = {round(math.degrees(p.slope), 6): p.gait for p in fine.points}
    far = coarse.points[-1].gait
    assert far is not None and far.stable
    # two Newton fixed points of the same map (tolerance 1e-9): 1e-7 has margin
    np.testing.assert_allclose(far.z, at[-2.0].z, atol=1e-7)
    assert coarse.edges[0].kind == WINDOW_END
