"""Parameter files: the designs in the repository load, and every kind of bad input is
rejected with a one-line ParameterError that names the offending key."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from physics_support import COMPASS_YAML, KNEED_YAML, variant

from uvg_ros.errors import ParameterError, UvgError
from uvg_ros.model import params as params_mod


def _load_error(tmp_path, data=None, text=None) -> str:
    """Write ``data`` (or raw ``text``) to a YAML file, load it, return the message."""
    path = tmp_path / "design.yaml"
    path.write_text(text if text is not None else yaml.safe_dump(data))
    with pytest.raises(ParameterError) as err:
        params_mod.load(path)
    message = str(err.value)
    assert "\n" not in message and message.startswith(str(path))
    return message


def _arc_points(n=7, centre=(0.02, -0.38), radius=0.12):
    betas = np.radians(np.linspace(-150.0, -30.0, n))
    return [[centre[0] + radius * math.cos(b), centre[1] + radius * math.sin(b)]
            for b in betas]


def _with_foot_points(points):
    return variant(lambda d: d["foot"].update(points=points))


# ------------------------------------------------------------------------ good input
@pytest.mark.parametrize("path", [COMPASS_YAML, KNEED_YAML], ids=lambda p: p.stem)
def test_repository_designs_load_and_round_trip(path):
    params = params_mod.load(path)
    assert isinstance(params, params_mod.BipedParams)
    assert params_mod.from_dict(params_mod.to_dict(params)) == params


def test_compass_gait_is_the_literature_walker():
    p = params_mod.load(COMPASS_YAML)
    assert (p.hip_mass, p.femur.mass + p.tibia.mass, p.leg_length) == (10.0, 5.0, 1.0)
    assert p.femur.com == 0.5 and p.knee.type == "rigid" and p.foot.type == "point"
    assert p.torso is None


def test_errors_are_uvg_errors():
    assert issubclass(ParameterError, UvgError)


# ------------------------------------------------------------------------- bad input
def test_missing_top_level_key(tmp_path):
    message = _load_error(tmp_path, variant(lambda d: d.pop("gravity")))
    assert "gravity" in message and "missing" in message


def test_missing_nested_key(tmp_path):
    message = _load_error(tmp_path, variant(lambda d: d["femur"].pop("mass")))
    assert "femur.mass" in message and "missing" in message


def test_unknown_key(tmp_path):
    message = _load_error(tmp_path, variant(lambda d: d["tibia"].update(weight=1.0)))
    assert "tibia.weight" in message and "not a known key" in message


def test_unknown_top_level_key(tmp_path):
    message = _load_error(tmp_path, variant(lambda d: d.update(feet=2)))
    assert "feet" in message and "not a known key" in message


def test_wrong_type_for_a_number(tmp_path):
    message = _load_error(tmp_path, variant(lambda d: d["femur"].update(mass="heavy")))
    assert "femur.mass" in message and "number" in message


def test_wrong_type_for_a_mapping(tmp_path):
    message = _load_error(tmp_path, variant(lambda d: d.update(tibia=[1.0, 0.2, 0.0, 0.4])))
    assert "tibia" in message and "mapping" in message


def test_boolean_is_not_a_number(tmp_path):
    message = _load_error(tmp_path, variant(lambda d: d.update(gravity=True)))
    assert "gravity" in message and "number" in message


@pytest.mark.parametrize("section, change, words", [
    ("tibia", {"mass": 0.0}, ("tibia.mass", "> 0")),      # a free knee needs a tibia mass
    ("torso", {"mass": -2.0}, ("torso.mass", "> 0")),
    ("femur", {"length": 0.0}, ("femur.length", "> 0")),
    (None, {"gravity": -9.81}, ("gravity", "> 0")),
    ("femur", {"inertia": -0.01}, ("femur.inertia", ">= 0")),
])
def test_out_of_range_numbers_name_their_key(tmp_path, section, change, words):
    message = _load_error(tmp_path, variant(
        lambda d: (d[section] if section else d).update(change)))
    assert all(w in message for w in words), message


def test_com_off_the_link(tmp_path):
    message = _load_error(tmp_path, variant(lambda d: d["tibia"].update(com=0.6)))
    assert "tibia.com" in message


def test_four_bar_that_cannot_close(tmp_path):
    bad = {"type": "fourbar", "femur_points": [[0.021, 0.0], [0.002, 0.023]],
           "tibia_points": [[-0.007, 0.019], [0.017, 0.035]], "range_deg": [-10.0, 100.0]}
    message = _load_error(tmp_path, variant(lambda d: d.update(knee=bad)))
    assert "knee" in message and "cannot close" in message


def test_foot_with_fewer_than_three_distinct_points(tmp_path):
    points = [[0.0, -0.5], [0.05, -0.49], [0.0, -0.5]]
    message = _load_error(tmp_path, _with_foot_points(points))
    assert "foot.points" in message and "3 distinct" in message


def test_foot_with_collinear_points(tmp_path):
    points = [[-0.05, -0.5], [0.0, -0.5], [0.05, -0.5], [0.1, -0.5]]
    message = _load_error(tmp_path, _with_foot_points(points))
    assert "foot.points" in message and "collinear" in message


def test_foot_point_inside_the_hull(tmp_path):
    points = _arc_points()
    points.insert(3, [0.02, -0.45])  # 5 cm inside the sole's lowest point
    message = _load_error(tmp_path, _with_foot_points(points))
    assert "foot.points[3]" in message and "inside" in message


def test_foot_point_that_is_not_a_pair(tmp_path):
    points = _arc_points()
    points[2] = [0.0]
    message = _load_error(tmp_path, _with_foot_points(points))
    assert "foot.points[2]" in message


def test_unknown_knee_type(tmp_path):
    message = _load_error(tmp_path, variant(lambda d: d["knee"].update(type="hinge")))
    assert "knee.type" in message


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.yaml"
    with pytest.raises(ParameterError, match="no such parameter file") as err:
        params_mod.load(path)
    assert str(path) in str(err.value)


def test_malformed_yaml(tmp_path):
    message = _load_error(tmp_path, text="gravity: 9.81\nfemur: {mass: 3.0, com: [0.2\n")
    assert "not valid YAML" in message and "line" in message


def test_yaml_that_is_not_a_mapping(tmp_path):
    message = _load_error(tmp_path, text="- 1\n- 2\n")
    assert "mapping" in message


def test_four_bar_needs_exactly_two_ligament_ends(tmp_path):
    message = _load_error(tmp_path, variant(
        lambda d: d["knee"]["femur_points"].append([0.0, 0.01])))
    assert "knee.femur_points" in message and "exactly 2" in message


def test_notes_must_be_text(tmp_path):
    message = _load_error(tmp_path, variant(lambda d: d.update(notes=[1, 2])))
    assert "notes" in message and "string" in message
