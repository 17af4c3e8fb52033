"""Geometry of the four-bar knee and of support-function feet."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from physics_support import contact_point, knee_position, kneed_dict, variant

from uvg_ros.errors import ParameterError
from uvg_ros.model import foot as foot_mod
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.foot import Foot, fit_points
from uvg_ros.model.fourbar import FourBar
from uvg_ros.model.names import HIP, leg_joints
from uvg_ros.model.params import FootParams


def _rot(theta, p):
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])


def _knee_params(knee):
    return params_mod.from_dict(variant(lambda d: d.update(knee=knee)))


# --------------------------------------------------------------------------- four-bar
FOURBAR = kneed_dict()["knee"]
PIN = {"type": "pin", "range_deg": [-10.0, 100.0]}


@pytest.mark.parametrize("knee", [FOURBAR, PIN], ids=["fourbar", "pin"])
def test_four_bar_loop_closure_over_the_knee_range(knee):
    params = _knee_params(knee)
    bar = FourBar.from_params(params)
    lo, hi = (math.radians(v) for v in knee["range_deg"])
    origins = []
    for th in np.linspace(lo, hi, 221):
        origin = np.array(bar.tibia_origin(th))
        origins.append(origin)
        for a, b, length in zip(bar.femur_points, bar.tibia_points, bar.lengths, strict=True):
            # the tibia-side end, in the femur frame: origin + R(-th) b
            end = origin + _rot(-th, b)
            # closed-form circle intersection: lengths hold to rounding
            assert abs(np.linalg.norm(np.array(a) - end) - length) < 1e-12
    origins = np.array(origins)
    # the branch never jumps: 0.5 deg steps move the tibia origin by well under 1 mm
    assert np.linalg.norm(np.diff(origins, axis=0), axis=1).max() < 1e-3
    # at zero flexion the tibia hangs from the femur's distal end
    np.testing.assert_allclose(bar.tibia_origin(0.0), (0.0, -params.femur.length), atol=1e-12)


def test_four_bar_ligaments_are_those_given():
    params = _knee_params(FOURBAR)
    bar = FourBar.from_params(params)
    distal = np.array([0.0, -params.femur.length])
    for a_given, b_given, a, b in zip(FOURBAR["femur_points"], FOURBAR["tibia_points"],
                                      bar.femur_points, bar.tibia_points, strict=True):
        np.testing.assert_allclose(a, distal + a_given, atol=1e-15)
        np.testing.assert_allclose(b, b_given, atol=1e-15)
    # a crossed four-bar's tibia origin really moves (it is no pin)
    assert np.linalg.norm(np.array(bar.tibia_origin(math.radians(90))) - distal) > 5e-3


def test_pin_knee_is_a_revolute_joint():
    params = _knee_params(PIN)
    bar = FourBar.from_params(params)
    for th in np.radians(np.linspace(-10.0, 100.0, 111)):
        # the tibia origin stays at the femur's distal end for every flexion
        np.testing.assert_allclose(bar.tibia_origin(th), (0.0, -params.femur.length),
                                   atol=1e-12)
    # and in the model: the foot hangs from the femur's end, whatever the flexion
    model = BipedModel(params)
    rng = np.random.default_rng(4)
    for _ in range(10):
        q = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-0.5, 1.5, 4),
                            [rng.uniform(0, math.pi)]])
        for leg in (1, 2):
            f, k = leg_joints(leg)
            femur_end = q[HIP] + _rot(q[f], (0.0, -params.femur.length))
            np.testing.assert_allclose(knee_position(params, q, leg), femur_end, atol=1e-12)
            th_t = q[f] - q[k]
            beta = np.clip(-math.pi / 2 - th_t, *model.foot.beta_range)
            expected = femur_end + _rot(th_t, model.foot.contact_point(beta))
            np.testing.assert_allclose(np.asarray(model.foot_point[leg](q)).ravel(), expected,
                                       atol=1e-12)


def test_four_bar_that_cannot_close_over_its_range_is_rejected():
    # closes at zero flexion, but its ligament circles separate from ~35 deg on
    bad = {"type": "fourbar", "femur_points": [[0.021, 0.0], [0.002, 0.023]],
           "tibia_points": [[-0.007, 0.019], [0.017, 0.035]], "range_deg": [-10.0, 100.0]}
    with pytest.raises(ParameterError, match=r"knee") as err:
        _knee_params(bad)
    assert "range_deg" in str(err.value) and "cannot close" in str(err.value)
    # the same mechanism over a range it can reach is fine
    _knee_params(dict(bad, range_deg=[-10.0, 20.0]))


# ------------------------------------------------------------------------------- feet
CENTRE, RADIUS = np.array([0.03, -0.35]), 0.2
NORMALS = np.radians(np.linspace(-140.0, -40.0, 15))
ARC_POINTS = CENTRE + RADIUS * np.column_stack([np.cos(NORMALS), np.sin(NORMALS)])


def test_circular_arc_given_as_points_fits_exactly():
    foot = fit_points(ARC_POINTS, order=2)
    # a circle is an exact order-1 support function: the fit is exact to rounding
    assert foot.fit_error < 1e-9
    assert foot.a0 == pytest.approx(RADIUS, abs=1e-9)
    np.testing.assert_allclose([foot.a[0], foot.b[0]], CENTRE, atol=1e-9)
    np.testing.assert_allclose(foot.a[1:] + foot.b[1:], 0.0, atol=1e-9)
    np.testing.assert_allclose(foot.beta_range, (NORMALS[0], NORMALS[-1]), atol=1e-9)


def _no_optimiser(*_args, **_kwargs):
    raise AssertionError("fitted again")


def test_a_foot_fit_is_kept_in_the_cache_and_read_back_bit_for_bit(tmp_path, monkeypatch):
    """Loading a design must not pay for SciPy's optimiser once its foot was fitted; the
    cached contour is the fitted one to the last bit (the model's fingerprint and the
    compiled libraries' names hash it)."""
    import scipy.optimize

    monkeypatch.setenv("UVG_ROS_CACHE", str(tmp_path))
    fresh = foot_mod._fit_points(ARC_POINTS, 2)
    assert fit_points(ARC_POINTS, order=2) == fresh
    assert len(list((tmp_path / "foot_fits").glob("*.json"))) == 1
    monkeypatch.setattr(scipy.optimize, "least_squares", _no_optimiser)
    assert fit_points(ARC_POINTS, order=2) == fresh  # read back, not fitted
    for points, order in ((ARC_POINTS, 3), (ARC_POINTS * 1.01, 2)):  # other fits
        with pytest.raises(AssertionError, match="fitted again"):
            fit_points(points, order=order)
    edited = tmp_path / "foot.py"  # the fitting code changed: fitted again
    edited.write_bytes(Path(foot_mod.__file__).read_bytes() + b"\n# edited\n")
    monkeypatch.setattr(foot_mod, "__file__", str(edited))
    with pytest.raises(AssertionError, match="fitted again"):
        fit_points(ARC_POINTS, order=2)


@pytest.mark.parametrize("record", [
    "not json",
    json.dumps({"a0": "wide"}),
    json.dumps({"a0": 0.2, "a": [0.03], "b": [-0.35, 0.0], "beta_range": [-2.4, -0.7],
                "fit_error": 0.0}),
    json.dumps({"a0": float("nan"), "a": [0.03, 0.0], "b": [-0.35, 0.0],
                "beta_range": [-2.4, -0.7], "fit_error": 0.0}),
], ids=["not-json", "wrong-type", "lengths-differ", "non-finite"])
def test_a_damaged_foot_fit_in_the_cache_is_fitted_again(tmp_path, monkeypatch, record):
    monkeypatch.setenv("UVG_ROS_CACHE", str(tmp_path))
    fresh = fit_points(ARC_POINTS, order=2)
    (path,) = (tmp_path / "foot_fits").glob("*.json")
    key = json.loads(path.read_text())["key"]
    path.write_text(json.dumps({"key": key, "value": json.loads(record)})
                    if record.startswith("{") else record)
    assert fit_points(ARC_POINTS, order=2) == fresh
    assert json.loads(path.read_text())["value"]["a0"] == fresh.a0  # and the record mended


def test_point_set_arc_rolls_like_the_analytic_arc():
    foot = fit_points(ARC_POINTS, order=2)
    betas = np.linspace(*foot.beta_range, 60)
    x, y = foot.contact_point(betas)
    np.testing.assert_allclose(x, CENTRE[0] + RADIUS * np.cos(betas), atol=1e-9)
    np.testing.assert_allclose(y, CENTRE[1] + RADIUS * np.sin(betas), atol=1e-9)
    # rolled arc length between any two normals is R times the angle between them
    s = foot.arc_length(betas)
    np.testing.assert_allclose(s - s[0], RADIUS * (betas - betas[0]), atol=1e-9)
    np.testing.assert_allclose(foot.curvature_radius(betas), RADIUS, atol=1e-9)


def test_arc_foot_is_the_same_circle():
    arc = Foot.from_params(FootParams("arc", center=tuple(CENTRE), radius=RADIUS,
                                      range_deg=(-140.0, -40.0)))
    fitted = fit_points(ARC_POINTS, order=2)
    betas = np.linspace(*arc.beta_range, 40)
    np.testing.assert_allclose(arc.contact_point(betas), fitted.contact_point(betas), atol=1e-9)
    np.testing.assert_allclose(arc.arc_length(betas) - arc.arc_length(betas[0]),
                               fitted.arc_length(betas) - fitted.arc_length(betas[0]),
                               atol=1e-9)


def test_point_foot_contact_is_fixed():
    foot = Foot.from_params(FootParams("point", position=(0.01, -0.5)))
    betas = np.linspace(*foot.beta_range, 50)
    x, y = foot.contact_point(betas)
    np.testing.assert_allclose(x, 0.01, atol=1e-15)
    np.testing.assert_allclose(y, -0.5, atol=1e-15)
    np.testing.assert_allclose(foot.arc_length(betas), 0.0, atol=1e-15)


def test_model_rolls_a_point_set_circle_like_a_wheel():
    """In the model, a circular foot given as points rolls without slipping: its centre
    stays one radius above the ground, directly over the contact, and advances by R per
    radian of rotation (X0 = 0 puts the centre at R * beta)."""
    model = BipedModel(params_mod.from_dict(variant(lambda d: d["foot"].update(
        points=ARC_POINTS.tolist(), fit_order=2))))
    rng = np.random.default_rng(5)
    for _ in range(20):
        z = np.concatenate([rng.uniform(-0.5, 0.5, 4), [1.5], np.zeros(5)])
        q, _ = model.state_from_reduced(z, 1)
        f, k = leg_joints(1)
        th_t = q[f] - q[k]
        centre = knee_position(model.params, q, 1) + _rot(th_t, CENTRE)
        beta = -math.pi / 2 - th_t
        np.testing.assert_allclose(centre, (RADIUS * beta, RADIUS), atol=1e-9)
        np.testing.assert_allclose(contact_point(model, q, 1), (RADIUS * beta, 0.0),
                                   atol=1e-9)
