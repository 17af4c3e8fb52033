"""Model error (``model.perturb``): factors scale what they name, the geometry of a
link's frame scales with its length, and factors of one are the design itself."""

from __future__ import annotations

import math

import design_support
import numpy as np
import pytest

from uvg_ros.errors import UvgError
from uvg_ros.model.fingerprint import fingerprint_sha256, model_fingerprint
from uvg_ros.model.foot import Foot
from uvg_ros.model.fourbar import FourBar
from uvg_ros.model.perturb import BODIES, QUANTITIES, perturbed

design = design_support.design


def test_factors_of_one_are_the_design(design):
    ones = {f"{b}.{q}": 1.0 for b in BODIES for q in QUANTITIES if b != "hip"} | {
        "hip.mass": 1.0}
    same = perturbed(design, ones)
    assert same == design
    assert fingerprint_sha256(model_fingerprint(same)) == \
        fingerprint_sha256(model_fingerprint(design))


def test_mass_of_every_body_and_of_one(design):
    heavier = perturbed(design, {"mass": 1.1})
    assert heavier.total_mass == pytest.approx(1.1 * design.total_mass, rel=1e-12)
    both = perturbed(design, {"mass": 1.1, "femur.mass": 1.2})
    assert both.femur.mass == pytest.approx(1.32 * design.femur.mass, rel=1e-12)
    assert both.tibia.mass == pytest.approx(1.1 * design.tibia.mass, rel=1e-12)
    assert both.femur.inertia == design.femur.inertia


def test_a_longer_tibia_carries_its_foot(design):
    longer = perturbed(design, {"tibia.length": 1.1})
    before, after = Foot.from_params(design.foot), Foot.from_params(longer.foot)
    for beta in np.linspace(*before.beta_range, 5):
        np.testing.assert_allclose(after.contact_point(beta), 1.1 * np.asarray(
            before.contact_point(beta)), rtol=1e-6, atol=1e-9)
    assert longer.tibia.length == pytest.approx(1.1 * design.tibia.length)


def test_a_longer_femur_moves_the_knee(design):
    longer = perturbed(design, {"femur.length": 1.05})
    grow = 0.05 * design.femur.length
    a, b = FourBar.from_params(design), FourBar.from_params(longer)
    # the tibia hangs from the femur's distal end: its origin moves down by the growth
    # at every flexion, and the joint's own geometry (ligament lengths) is unchanged
    for flexion in (0.0, 0.5, 1.2):
        (x0, y0), (x1, y1) = a.tibia_origin(flexion), b.tibia_origin(flexion)
        assert (x1, y1) == pytest.approx((x0, y0 - grow), abs=1e-12)
    assert b.lengths == pytest.approx(a.lengths)


@pytest.mark.parametrize("factors, named", [
    ({"femur.weight": 1.1}, "femur.weight"), ({"knee.mass": 1.1}, "knee.mass"),
    ({"hip.length": 1.1}, "hip has no length"), ({"mass": 0.0}, "> 0"),
    ({"mass": math.nan}, "> 0"), ({"femur.com": 10.0}, "beyond its length"),
])
def test_bad_factors_are_named(design, factors, named):
    with pytest.raises(UvgError, match=named):
        perturbed(design, factors)
