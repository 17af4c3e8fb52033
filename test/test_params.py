"""Parameter files: the designs in the repository load, and every kind of bad input is
rejected with a one-line ParameterError that names the offending key."""

from __future__ import annotations

import math
import subprocess
import sys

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


BIPED_YAML = COMPASS_YAML.with_name("biped.yaml")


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


# -------------------------------------------------------------- YAML 1.2 numbers
def _yaml_with(tmp_path, section, key, literal):
    """The kneed fixture as YAML text with ``section.key`` written as ``literal``."""
    data = variant(lambda d: d[section].update({key: "LITERAL"}))
    path = tmp_path / "design.yaml"
    text = yaml.safe_dump(data)
    assert text.count("LITERAL") == 1
    path.write_text(text.replace("LITERAL", literal))
    return path


@pytest.mark.parametrize("literal, value", [
    ("5e3", 5000.0), ("5E+3", 5000.0), ("+2e3", 2000.0), ("2.5e3", 2500.0), ("2000", 2000.0),
])
def test_yaml_1_2_floats_are_numbers(tmp_path, literal, value):
    # YAML 1.1 (PyYAML's default) reads 5e3 as text; YAML 1.2 as the float 5000.
    params = params_mod.load(_yaml_with(tmp_path, "kneecap", "stiffness", literal))
    assert params.kneecap.stiffness == value


def test_small_yaml_1_2_float(tmp_path):
    params = params_mod.load(_yaml_with(tmp_path, "kneecap", "damping", "1e-3"))
    assert params.kneecap.damping == 0.001


@pytest.mark.parametrize("literal", ["5e3x", "1e5 kg", "e5", "heavy"])
def test_text_that_only_looks_numeric_stays_text(tmp_path, literal):
    path = _yaml_with(tmp_path, "tibia", "mass", literal)
    with pytest.raises(ParameterError) as err:
        params_mod.load(path)
    assert str(err.value) == f"{path}: tibia.mass must be a number (got {literal!r})"


@pytest.mark.parametrize("literal", [".nan", ".NaN", ".inf", "-.inf", "+.Inf"])
def test_nan_and_infinity_are_refused(tmp_path, literal):
    path = _yaml_with(tmp_path, "tibia", "mass", literal)
    with pytest.raises(ParameterError) as err:
        params_mod.load(path)
    assert str(err.value).startswith(f"{path}: tibia.mass must be finite")


# ---------------------------------------------------------------- physical ranges
@pytest.mark.parametrize("section, key, literal, words", [
    ("tibia", "mass", "1.0e+300", "tibia.mass must be from 1e-06 to 100000 kg"),
    ("tibia", "mass", "1e-300", "tibia.mass must be from 1e-06 to 100000 kg"),
    ("femur", "length", "1e4", "femur.length must be from 0.001 to 100 m"),
    ("femur", "inertia", "1e12", "femur.inertia must be from 0 to 1e+09 kg m^2"),
    ("torso", "mass", "2e5", "torso.mass must be from 1e-06 to 100000 kg"),
    (None, "gravity", "1e6", "gravity must be from 0.01 to 1000 m/s^2"),
    (None, "hip_mass", "1e200", "hip_mass must be from 0 to 100000 kg"),
    ("kneecap", "stiffness", "1e300", "kneecap.stiffness must be from 0 to 1e+08 N m/rad"),
    ("kneecap", "engage_deg", "1e9", "kneecap.engage_deg must be from -360 to 360 deg"),
])
def test_values_outside_the_physical_range_name_their_key(tmp_path, section, key, literal,
                                                          words):
    data = variant(lambda d: (d[section] if section else d).update({key: "LITERAL"}))
    message = _load_error(tmp_path, text=yaml.safe_dump(data).replace("LITERAL", literal))
    assert message == f"{tmp_path / 'design.yaml'}: {words} (got {float(literal):g})"


def test_foot_point_far_away(tmp_path):
    points = _arc_points()
    points[4] = [0.02, -1e300]
    message = _load_error(tmp_path, _with_foot_points(points))
    assert "foot.points[4][1] must be from -100 to 100 m" in message


def test_bounds_hold_the_repository_designs():
    # Every design in the repository is well inside the ranges (no false refusals).
    for path in (COMPASS_YAML, KNEED_YAML, BIPED_YAML):
        params_mod.load(path)


# ------------------------------------------------------------ ranges and fit order
def test_decreasing_knee_range(tmp_path):
    message = _load_error(tmp_path, variant(
        lambda d: d["knee"].update(range_deg=[100.0, -10.0])))
    assert message.endswith("knee.range_deg must be increasing (got [100.0, -10.0])")


def test_decreasing_arc_foot_range(tmp_path):
    foot = {"type": "arc", "center": [0.02, -0.38], "radius": 0.12,
            "range_deg": [-30.0, -150.0]}
    message = _load_error(tmp_path, variant(lambda d: d.update(foot=foot)))
    assert message.endswith("foot.range_deg must be increasing (got [-30.0, -150.0])")


@pytest.mark.parametrize("order", [0, 7, 2.5, True, "2"])
def test_bad_fit_order(tmp_path, order):
    message = _load_error(tmp_path, variant(lambda d: d["foot"].update(fit_order=order)))
    assert message.endswith(f"foot.fit_order must be an integer from 1 to 6 (got {order!r})")


# -------------------------------------------------------------- the command line
@pytest.mark.parametrize("command", [["passive", "--slope", "-0.6"], ["walk"]],
                         ids=["passive", "walk"])
def test_the_cli_refuses_a_huge_mass_in_one_line(tmp_path, command):
    data = yaml.safe_load(BIPED_YAML.read_text())
    data["tibia"]["mass"] = "LITERAL"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data).replace("LITERAL", "1.0e+300"))
    done = subprocess.run([sys.executable, "-m", "uvg_ros.cli", command[0], "--params",
                           str(path), *command[1:]], capture_output=True, text=True,
                          timeout=120, stdin=subprocess.DEVNULL)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr == (f"uvg-ros: error: {path}: tibia.mass must be from 1e-06 to "
                           "100000 kg (got 1e+300)\n")
