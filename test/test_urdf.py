"""The design's URDF (uvg_ros.model.urdf) and `uvg-ros urdf`: it parses, names the frames
of /tf and only those, carries the design's mass properties, and its joints driven by
the /joint_states values give /tf's frames (exactly for pin knees); the command writes
it and refuses bad input in one line with exit 2."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from functools import cache

import numpy as np
import pytest
from physics_support import BIPED_YAML, COMPASS_YAML, ROOT, kneed_dict
from test_frames import SAME_ARITHMETIC, world_poses

from uvg_ros.cli.main import main
from uvg_ros.model import frames
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.urdf import urdf_text
from uvg_ros.ros.topics import joint_names, joint_view


def _robot(params):
    return ET.fromstring(urdf_text(params))


def _floats(text):
    return np.array([float(v) for v in text.split()])


def _links(robot):
    return {link.get("name"): link for link in robot.findall("link")}


def _joints(robot):
    return {joint.get("name"): joint for joint in robot.findall("joint")}


@cache
def _pin_torso_params():
    data = kneed_dict()
    data["knee"] = {"type": "pin", "range_deg": [-10.0, 100.0]}
    return params_mod.from_dict(data)


DESIGNS = {"biped": lambda: params_mod.load(BIPED_YAML),
           "compass": lambda: params_mod.load(COMPASS_YAML),
           "kneed": lambda: params_mod.from_dict(kneed_dict()),
           "pin_torso": _pin_torso_params}


@pytest.mark.parametrize("design", sorted(DESIGNS))
def test_links_and_joints_are_the_frames_tree(design):
    params = DESIGNS[design]()
    robot = _robot(params)
    assert robot.tag == "robot" and robot.get("name") == params.name
    edges = frames.tree(params.torso is not None)
    # odom -> hip is the floating base: in /tf, not in the URDF, which is rooted at hip
    assert edges[0] == (frames.FIXED_FRAME, frames.BASE_FRAME)
    assert set(_links(robot)) == {child for _, child in edges}
    pairs = [(j.find("parent").get("link"), j.find("child").get("link"))
             for j in _joints(robot).values()]
    assert sorted(pairs) == sorted(edges[1:])


@pytest.mark.parametrize("design", sorted(DESIGNS))
def test_mass_properties_are_the_designs(design):
    params = DESIGNS[design]()
    links = _links(_robot(params))
    masses = {name: float(link.find("inertial/mass").get("value"))
              for name, link in links.items() if link.find("inertial") is not None}
    assert sum(masses.values()) == pytest.approx(params.total_mass, rel=1e-15)
    expected = {frames.BASE_FRAME: (params.hip_mass, (0.0, 0.0, 0.0), 0.0)}
    for leg in (1, 2):
        expected[frames.femur_frame(leg)] = (params.femur.mass, (0, 0, -params.femur.com),
                                             params.femur.inertia)
        expected[frames.tibia_frame(leg)] = (params.tibia.mass, (0, 0, -params.tibia.com),
                                             params.tibia.inertia)
    if params.torso is not None:
        expected[frames.TORSO_FRAME] = (params.torso.mass, (params.torso.com, 0, 0),
                                        params.torso.inertia)
    for name, (mass, com, inertia) in expected.items():
        inertial = links[name].find("inertial")
        if mass == 0.0:
            assert inertial is None, name
            continue
        assert float(inertial.find("mass").get("value")) == mass
        np.testing.assert_array_equal(_floats(inertial.find("origin").get("xyz")), com)
        moments = inertial.find("inertia").attrib
        assert float(moments["iyy"]) == inertia  # the plane's normal: the model's moment
        ixx, iyy, izz = (float(moments[k]) for k in ("ixx", "iyy", "izz"))
        # a thin rod: none about its own axis (the torso's local x, the legs' local z)
        along, across = (ixx, izz) if name == frames.TORSO_FRAME else (izz, ixx)
        assert (along, across) == (0.0, inertia), name
        assert ixx + iyy >= izz and iyy + izz >= ixx and izz + ixx >= iyy


def _axis_rotation(axis, angle):
    """Rodrigues: rotation by ``angle`` about the unit ``axis``."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _rpy(roll, pitch, yaw):
    return (_axis_rotation((0, 0, 1), yaw) @ _axis_rotation((0, 1, 0), pitch)
            @ _axis_rotation((1, 0, 0), roll))


def _urdf_poses(robot, base, positions):
    """link -> (R, origin) in odom: the URDF's joints at ``positions`` from ``base``."""
    poses = {frames.BASE_FRAME: base}
    pending = list(_joints(robot).values())
    while pending:
        joint = next(j for j in pending if j.find("parent").get("link") in poses)
        pending.remove(joint)
        rot, origin = poses[joint.find("parent").get("link")]
        local = _rpy(*_floats(joint.find("origin").get("rpy")))
        if joint.get("type") != "fixed":
            local = local @ _axis_rotation(_floats(joint.find("axis").get("xyz")),
                                           positions[joint.get("name")])
        poses[joint.find("child").get("link")] = (
            rot @ local, origin + rot @ _floats(joint.find("origin").get("xyz")))
    return poses


def _random_q(model, rng):
    q = np.zeros(model.n)
    q[:2] = rng.uniform(-1, 1, 2)
    q[2:] = rng.uniform(-1, 1, model.n - 2)
    q[[3, 5]] = rng.uniform(*np.radians(model.params.knee.range_deg), 2)
    return q


@pytest.mark.parametrize("design", ["pin_torso", "kneed"])
def test_joints_at_the_joint_states_values_give_the_tf_frames(design):
    """robot_state_publisher's view: the URDF driven by /joint_states (names and values
    of ``ros.topics.joint_view``) lands every link on its /tf frame; a four-bar knee's
    tibia (and foot) only by the four-bar's shift of the tibia origin, which /tf has."""
    model = BipedModel(DESIGNS[design]())
    robot = _robot(model.params)
    rng = np.random.default_rng(11)
    for _ in range(10):
        q = _random_q(model, rng)
        position, _, _ = joint_view(model.actuation, q, np.zeros(model.n), np.zeros(4))
        tf = world_poses(frames.link_transforms(model, q))
        urdf = _urdf_poses(robot, tf[frames.BASE_FRAME],
                           dict(zip(joint_names(model.n), position, strict=True)))
        assert set(urdf) == set(tf) - {frames.FIXED_FRAME}
        for link, (rot, origin) in urdf.items():
            np.testing.assert_allclose(rot, tf[link][0], rtol=0, atol=SAME_ARITHMETIC)
            moved = link.startswith(("tibia", "foot")) and design == "kneed"
            if not moved:
                np.testing.assert_allclose(origin, tf[link][1], rtol=0, atol=SAME_ARITHMETIC)
        if design == "kneed":
            for leg in (1, 2):  # the pin sits where the four-bar puts the tibia at flexion 0
                f = 2 * leg
                shift = np.subtract(model.knee.tibia_origin(q[f + 1]), model.knee.tibia_origin(0.0))
                rot = tf[frames.femur_frame(leg)][0]
                np.testing.assert_allclose(
                    tf[frames.tibia_frame(leg)][1] - urdf[frames.tibia_frame(leg)][1],
                    rot @ frames.point_3d(shift), rtol=0, atol=SAME_ARITHMETIC)


def test_knee_limits_are_the_designs_range_and_rigid_knees_are_fixed():
    joints = _joints(_robot(DESIGNS["kneed"]()))
    for leg in (1, 2):
        knee = joints[f"leg{leg}_knee"]
        assert knee.get("type") == "revolute"
        limit = knee.find("limit")
        assert (float(limit.get("lower")), float(limit.get("upper"))) == (
            math.radians(-10.0), math.radians(100.0))
        for name in (f"leg{leg}_hip", "torso"):
            assert joints[name].get("type") == "continuous"
    compass = _joints(_robot(DESIGNS["compass"]()))
    assert {compass[f"leg{leg}_knee"].get("type") for leg in (1, 2)} == {"fixed"}
    assert "torso" not in compass


def test_an_arc_foot_is_drawn_as_its_circle():
    data = kneed_dict()
    data["foot"] = {"type": "arc", "center": [0.02, -0.38], "radius": 0.12,
                    "range_deg": [-160.0, -20.0]}
    robot = _robot(params_mod.from_dict(data))
    joint = _joints(robot)["leg1_foot"]
    visual = _links(robot)["foot_1"].find("visual")
    centre = _floats(joint.find("origin").get("xyz")) + _floats(visual.find("origin").get("xyz"))
    assert centre[[0, 2]] == pytest.approx([0.02, -0.38], abs=1e-12)
    assert float(visual.find("geometry/cylinder").get("radius")) == pytest.approx(0.12,
                                                                                  abs=1e-12)


# ------------------------------------------------------------------------------ CLI
def _urdf(capsys, *argv):
    """(exit code, stdout, stderr) of ``uvg-ros urdf ARGV``; a failure says one line."""
    code = main(["urdf", *argv])
    out, err = capsys.readouterr()
    if code:
        assert len(err.strip().splitlines()) == 1 and err.startswith("uvg-ros: error: "), err
    return code, out, err


def test_the_command_prints_and_writes_the_urdf(capsys, tmp_path):
    expected = urdf_text(params_mod.load(BIPED_YAML))
    code, out, err = _urdf(capsys, "--params", str(BIPED_YAML))
    assert (code, out, err) == (0, expected, "")
    target = tmp_path / "biped.urdf"
    code, out, err = _urdf(capsys, "--params", str(BIPED_YAML), "-o", str(target))
    assert (code, out, err) == (0, "", "")
    assert target.read_text() == expected


@pytest.mark.parametrize("where", ["no_directory", "a_directory"])
def test_the_command_refuses_an_unwritable_output_before_the_work(capsys, tmp_path, where):
    target = tmp_path / "missing" / "x.urdf" if where == "no_directory" else tmp_path
    # a params file that does not exist: the output is refused first, so it is named
    code, out, err = _urdf(capsys, "--params", "/nonexistent/design.yaml", "-o", str(target))
    assert code == 2 and out == ""
    assert str(target) in err
    assert not (tmp_path / "missing").exists()


def test_a_file_that_cannot_be_written_is_one_line(capsys):
    """/proc/version: refused by the check, or, for root (whom os.access lets through),
    by the write itself; either way one line naming it, exit 2."""
    code, out, err = _urdf(capsys, "--params", str(BIPED_YAML), "-o", "/proc/version")
    assert code == 2 and out == "" and "/proc/version" in err


def test_the_command_refuses_a_file_that_is_not_a_biped(capsys, tmp_path):
    target = tmp_path / "x.urdf"
    code, out, err = _urdf(capsys, "--params", str(ROOT / "config" / "uvg.yaml"), "-o",
                           str(target))
    assert code == 2 and out == ""
    assert "uvg.yaml" in err
    assert not target.exists()
