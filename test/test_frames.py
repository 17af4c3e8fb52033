"""Link frames for /tf (uvg_ros.model.frames): the chain of 3-D transforms, composed here
with rotation matrices built from the quaternions, lands on the stick figure's points
(the model's own kinematics), in the x-z plane; pin knees turn the tibia by exactly the
flexion; quaternions are unit; feet are rigid with their tibias."""

from __future__ import annotations

import math

import numpy as np
import pytest
from physics_support import kneed_model, pin_arc_model

from uvg_ros.model import frames
from uvg_ros.model.names import HIP, TORSO, leg_joints
from uvg_ros.model.stick import stick_points

# The transforms and stick.py evaluate the same closed forms (four-bar, foot contour) in
# float64 on O(1 m) values, in a different order (stick's foot point is generated C):
# they agree to a few ulps of a metre, far inside 1e-12 m.
SAME_ARITHMETIC = 1e-12


def rotation_matrix(quat):
    x, y, z, w = quat
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def world_poses(transforms):
    """frame -> (R, origin) in odom, composing the edges (parents come first)."""
    world = {frames.FIXED_FRAME: (np.eye(3), np.zeros(3))}
    for t in transforms:
        rot, origin = world[t.parent]
        world[t.child] = (rot @ rotation_matrix(t.rotation), origin + rot @ np.array(t.translation))
    return world


def _random_states(model, count, seed):
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(count):
        q = np.zeros(model.n)
        q[HIP] = rng.uniform(-2.0, 2.0, 2)
        for leg in (1, 2):
            f, k = leg_joints(leg)
            q[f] = rng.uniform(-1.0, 1.0)
            lo, hi = np.radians(model.params.knee.range_deg)
            q[k] = rng.uniform(lo, hi)
        if model.has_torso:
            q[TORSO] = rng.uniform(-math.pi, math.pi)
        states.append(q)
    return states


def _plane(point3):
    """The model (x, y) of a 3-D point, after checking it lies in the sagittal plane."""
    assert abs(point3[1]) <= SAME_ARITHMETIC
    return np.array([point3[0], point3[2]])


@pytest.mark.parametrize("model_of", [kneed_model, pin_arc_model],
                         ids=["fourbar_torso", "pin_arc_no_torso"])
def test_the_chain_lands_on_the_stick_figure(model_of):
    model = model_of()
    for q in _random_states(model, 20, seed=3):
        world = world_poses(frames.link_transforms(model, q))
        stick = stick_points(model, q)
        np.testing.assert_allclose(_plane(world["hip"][1]), q[HIP], rtol=0,
                                   atol=SAME_ARITHMETIC)
        for leg in (1, 2):
            f, k = leg_joints(leg)
            knee = _plane(world[frames.tibia_frame(leg)][1])
            np.testing.assert_allclose(knee, stick[f"leg{leg}"][1], rtol=0,
                                       atol=SAME_ARITHMETIC)
            # the lowest point, given in the tibia frame, moved into the foot frame
            rot, origin = world[frames.foot_frame(leg)]
            lowest = np.subtract(frames.lowest_point_in_tibia(model, q[f] - q[k]),
                                 frames.sole(model))
            foot = _plane(origin + rot @ np.array(frames.point_3d(lowest)))
            np.testing.assert_allclose(foot, stick[f"leg{leg}"][2], rtol=0,
                                       atol=SAME_ARITHMETIC)
        if model.has_torso:
            rot, origin = world[frames.TORSO_FRAME]
            tip = _plane(origin + rot @ np.array([model.params.torso.length, 0.0, 0.0]))
            np.testing.assert_allclose(tip, stick["torso"][1], rtol=0, atol=SAME_ARITHMETIC)


def test_links_hang_along_minus_z_and_turn_forward_with_positive_angles():
    """The 3-D convention itself: at zero angles a femur points down -z; a positive femur
    angle puts its distal end ahead (+x); nothing leaves the plane y = 0."""
    model = pin_arc_model()
    lf = model.params.femur.length
    q = np.zeros(model.n)
    rot, _ = world_poses(frames.link_transforms(model, q))[frames.femur_frame(1)]
    np.testing.assert_allclose(rot @ [0.0, 0.0, -lf], [0.0, 0.0, -lf], atol=1e-15)
    q[2] = 0.3
    rot, _ = world_poses(frames.link_transforms(model, q))[frames.femur_frame(1)]
    np.testing.assert_allclose(rot @ [0.0, 0.0, -lf],
                               [lf * math.sin(0.3), 0.0, -lf * math.cos(0.3)], atol=1e-15)


def test_a_pin_knee_turns_the_tibia_by_exactly_the_flexion():
    model = pin_arc_model()
    lf = model.params.femur.length
    for flexion in np.radians([-10.0, 0.0, 7.5, 45.0, 99.0]):
        q = np.zeros(model.n)
        q[3] = flexion
        edge = next(t for t in frames.link_transforms(model, q)
                    if t.child == frames.tibia_frame(1))
        x, y, z, w = edge.rotation
        assert x == 0.0 and z == 0.0
        # about -y by -flexion: the tibia swings back as the knee flexes
        assert 2 * math.atan2(-y, w) == pytest.approx(-flexion, abs=1e-15)
        # the pin: the tibia's origin stays at the femur's distal end
        np.testing.assert_allclose(edge.translation, [0.0, 0.0, -lf], rtol=0,
                                   atol=SAME_ARITHMETIC)


def test_a_fourbar_tibia_origin_moves_with_flexion():
    """The crossed four-bar is not a pin: the /tf tibia origin leaves the femur's end."""
    model = kneed_model()
    lf = model.params.femur.length
    q = np.zeros(model.n)
    q[3] = math.radians(60.0)
    edge = next(t for t in frames.link_transforms(model, q)
                if t.child == frames.tibia_frame(1))
    assert np.linalg.norm(np.subtract(edge.translation, [0.0, 0.0, -lf])) > 1e-3 * lf


@pytest.mark.parametrize("model_of", [kneed_model, pin_arc_model])
def test_quaternions_are_unit_and_the_tree_is_rooted_at_odom(model_of):
    model = model_of()
    for q in _random_states(model, 10, seed=5):
        transforms = frames.link_transforms(model, q)
        assert [(t.parent, t.child) for t in transforms] == frames.tree(model.has_torso)
        for t in transforms:
            assert sum(c * c for c in t.rotation) == pytest.approx(1.0, abs=1e-15)
    children = [child for _, child in frames.tree(model.has_torso)]
    assert len(set(children)) == len(children) and frames.FIXED_FRAME not in children


def test_the_foot_frame_is_rigid_with_the_tibia():
    model = kneed_model()
    seen = set()
    for q in _random_states(model, 10, seed=7):
        world = world_poses(frames.link_transforms(model, q))
        for leg in (1, 2):
            tibia_rot, tibia_origin = world[frames.tibia_frame(leg)]
            foot_rot, foot_origin = world[frames.foot_frame(leg)]
            np.testing.assert_allclose(foot_rot, tibia_rot, atol=1e-15)
            offset = tibia_rot.T @ (foot_origin - tibia_origin)
            seen.add(tuple(np.round(offset, 12)))
    assert len(seen) == 1
    # and the sole is where the foot touches level ground with the tibia vertical
    q = np.zeros(model.n)
    q[HIP] = (0.1, 0.5)
    world = world_poses(frames.link_transforms(model, q))
    np.testing.assert_allclose(_plane(world[frames.foot_frame(1)][1]),
                               stick_points(model, q)["leg1"][2], rtol=0,
                               atol=SAME_ARITHMETIC)


def test_frame_names_are_the_topics_frames():
    """The /base_pose and /joint_states frames the ROS side already publishes."""
    from uvg_ros.ros import topics

    assert frames.FIXED_FRAME == topics.FIXED_FRAME
    assert frames.BASE_FRAME == topics.BASE_FRAME
