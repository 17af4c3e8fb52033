"""A URDF of the design, for /robot_description: the tree of ``frames.py``, the design's
mass properties, simple visual shapes.

* **Root and floating base.** The URDF is rooted at the base link ``hip``; ``odom ->
  hip`` is not in it but in /tf (``frames.link_transforms``), as REP 105 has odometry
  publish ``odom -> base``. A URDF ``planar`` joint has no counterpart in kdl_parser
  (robot_state_publisher's parser makes it a fixed joint, published as a static
  identity), and a prismatic x/z chain needs massless links that /tf never names.
* **Joints** are those of /joint_states, named and valued alike (``ros.topics``):
  ``torso`` (hip -> torso, continuous, the torso angle th_c), ``leg{j}_hip`` (torso ->
  femur_j, continuous, the hip motor's angle th_jf - th_c; hip -> femur_j, th_jf, on
  the passive biped), ``leg{j}_knee`` (femur_j -> tibia_j, revolute over
  ``knee.range_deg``, the flexion; fixed for rigid knees) and the fixed
  ``leg{j}_foot`` (tibia_j -> foot_j at the sole). Axes are -y for the model's
  counter-clockwise angles and +y for the flexion (it turns the tibia clockwise).
* **The knee.** The crossed four-bar is a closed chain, which URDF cannot express: the
  knee joint is a pin at the femur's distal end, where the four-bar puts the tibia
  origin at zero flexion. It carries the joint's name and limits; /tf carries the true
  tibia pose. With /joint_states, robot_state_publisher reproduces /tf exactly for pin
  knees; a four-bar's tibia origin drifts from the pin as the knee flexes
  (config/biped.yaml: 1.3 mm at 30 deg, 15 mm at 120 deg).
* **Mass properties** are the design's, in the link frames (``params.py``): femur and
  tibia COM at ``com`` down the link (-z), the torso's at ``com`` along its local +x,
  the hip mass at the hip. The planar model gives one moment of inertia, about the
  plane's normal (iyy); the other two are those of a thin rod along the link (about
  its axis 0, across it iyy), which keeps the tensor physical (triangle inequality).
  The feet carry no mass: the tibia's mass and inertia include its foot, as in the model.
* **Visuals** are mesh-free: links are cylinders (the torso a box) of a radius chosen for
  the view (the design has no widths); leg 1 is drawn at +y, leg 2 at -y so that the
  legs do not hide each other (visual origins only: every frame and COM stays at y = 0).
  A foot is drawn as a cylinder across the plane whose circle is the contour's
  osculating circle at the sole: the exact shape of an arc foot, and of a fitted foot
  where it meets the ground standing (the comment beside it gives its largest miss of
  the contour over the contour's range); a point foot is a sphere resting on its point.
* **Limits.** The knee's position limits are ``knee.range_deg``; the design names no
  motor ratings, so effort and velocity are 0 (the run file's ``torque_limits`` bound
  the commands); hips and torso turn freely (continuous).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from uvg_ros.model import frames
from uvg_ros.model.params import BipedParams

#: Visual radius of the links, as a fraction of the leg length (a drawing choice).
LINK_RADIUS = 0.03
#: Lateral distance of each leg's drawing from the plane, as a fraction of the leg length.
LEG_OFFSET = 0.1
#: Axis of a joint turning its child by the model's counter-clockwise angle.
COUNTER_CLOCKWISE = (0.0, -1.0, 0.0)
#: Axis of the knee: flexion turns the tibia clockwise (tibia angle th_f - th_k).
FLEXION = (0.0, 1.0, 0.0)


def leg_joint(leg: int, part: str) -> str:
    """A leg's joint name as /joint_states names it: ``leg1_hip``, ``leg2_knee``, ..."""
    return f"leg{leg}_{part}"


#: The torso joint (hip -> torso), as in /joint_states.
TORSO_JOINT = "torso"


def _numbers(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _origin(parent: ET.Element, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> None:
    ET.SubElement(parent, "origin", xyz=_numbers(xyz), rpy=_numbers(rpy))


def _inertial(link: ET.Element, mass: float, com, inertia: float, along: str) -> None:
    """Mass ``mass`` at ``com`` (3-D, link frame), ``inertia`` about the plane's normal;
    ``along`` is the link's axis ("x" or "z"), about which a thin rod has none."""
    if mass <= 0.0:
        return  # a massless link (the hip of a design without hip mass) has no inertial
    inertial = ET.SubElement(link, "inertial")
    _origin(inertial, com)
    ET.SubElement(inertial, "mass", value=repr(float(mass)))
    ixx, izz = (0.0, inertia) if along == "x" else (inertia, 0.0)
    ET.SubElement(inertial, "inertia", ixx=repr(ixx), ixy="0.0", ixz="0.0",
                  iyy=repr(float(inertia)), iyz="0.0", izz=repr(izz))


def _visual(link: ET.Element, shape: str, material: str, xyz, rpy=(0.0, 0.0, 0.0),
            **size: str) -> None:
    visual = ET.SubElement(link, "visual")
    _origin(visual, xyz, rpy)
    geometry = ET.SubElement(visual, "geometry")
    ET.SubElement(geometry, shape, dict(size))
    ET.SubElement(visual, "material", name=material)


def _joint(robot: ET.Element, name: str, kind: str, parent: str, child: str, xyz=(0, 0, 0),
           axis=None, limits=None) -> None:
    joint = ET.SubElement(robot, "joint", name=name, type=kind)
    _origin(joint, xyz)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    if axis is not None:
        ET.SubElement(joint, "axis", xyz=_numbers(axis))
    if limits is not None:
        ET.SubElement(joint, "limit", lower=repr(limits[0]), upper=repr(limits[1]),
                      effort="0.0", velocity="0.0")


def foot_circle(skeleton: frames.Kinematics) -> tuple[tuple[float, float], float, float]:
    """(centre (foot frame, model x y; m), radius (m), largest miss of the contour (m)):
    the contour's osculating circle at the sole, and how far the contour strays from it
    over its normal range."""
    foot = skeleton.foot
    lo, hi = foot.beta_range
    beta = min(max(-0.5 * math.pi, lo), hi)
    radius = float(foot.curvature_radius(beta))
    normal = np.array([math.cos(beta), math.sin(beta)])
    centre = -radius * normal  # from the sole, whose outward normal is ``normal``
    sole = np.array(frames.sole(skeleton))
    grid = np.linspace(lo, hi, 181)
    contour = np.column_stack(foot.contact_point(grid)) - sole
    miss = float(np.max(np.abs(np.linalg.norm(contour - centre, axis=1) - radius)))
    return (float(centre[0]), float(centre[1])), radius, miss


def _leg(robot: ET.Element, skeleton: frames.Kinematics, leg: int, femur_parent: str, radius: float,
         offset: float) -> None:
    p = skeleton.params
    side = offset if leg == 1 else -offset
    material = f"leg{leg}"
    femur, tibia, foot = (frames.femur_frame(leg), frames.tibia_frame(leg),
                          frames.foot_frame(leg))
    for name, link_params in ((femur, p.femur), (tibia, p.tibia)):
        link = ET.SubElement(robot, "link", name=name)
        _inertial(link, link_params.mass, (0.0, 0.0, -link_params.com), link_params.inertia,
                  "z")
        _visual(link, "cylinder", material, (0.0, side, -0.5 * link_params.length),
                radius=repr(radius), length=repr(link_params.length))
    link = ET.SubElement(robot, "link", name=foot)
    (cx, cy), foot_radius, miss = foot_circle(skeleton)
    if foot_radius > 0.0:
        link.append(ET.Comment(f" the contour's osculating circle at the sole; largest miss "
                               f"of the contour {miss * 1000:.2f} mm "))
        # across the plane: the cylinder's axis (local z) turned onto y
        _visual(link, "cylinder", material, (cx, side, cy), (0.5 * math.pi, 0.0, 0.0),
                radius=repr(foot_radius), length=repr(2 * radius))
    else:
        _visual(link, "sphere", material, (0.0, side, radius), radius=repr(radius))
    _joint(robot, leg_joint(leg, "hip"), "continuous", femur_parent, femur, axis=COUNTER_CLOCKWISE)
    knee_at = frames.point_3d(skeleton.knee.tibia_origin(0.0, np))
    if p.knee.type == "rigid":
        _joint(robot, leg_joint(leg, "knee"), "fixed", femur, tibia, knee_at)
    else:
        limits = tuple(math.radians(v) for v in p.knee.range_deg)
        _joint(robot, leg_joint(leg, "knee"), "revolute", femur, tibia, knee_at, FLEXION,
               limits)
    sole = frames.point_3d(frames.sole(skeleton))
    _joint(robot, leg_joint(leg, "foot"), "fixed", tibia, foot, sole)


def urdf_tree(params: BipedParams) -> ET.Element:
    """The ``<robot>`` element of the design."""
    skeleton = frames.Skeleton.from_params(params)
    radius = LINK_RADIUS * params.leg_length
    offset = LEG_OFFSET * params.leg_length
    robot = ET.Element("robot", name=params.name)
    robot.append(ET.Comment(" generated from the design by `uvg-ros urdf`; frames and "
                            "conventions: uvg_ros/model/frames.py and urdf.py. The knee "
                            "joints are pins for names and limits: /tf carries the "
                            "four-bar's true tibia pose "))
    for name, rgba in (("body", "0.55 0.55 0.6 1"), ("leg1", "0.85 0.35 0.2 1"),
                       ("leg2", "0.2 0.45 0.85 1")):
        ET.SubElement(ET.SubElement(robot, "material", name=name), "color", rgba=rgba)
    hip = ET.SubElement(robot, "link", name=frames.BASE_FRAME)
    _inertial(hip, params.hip_mass, (0.0, 0.0, 0.0), 0.0, "z")
    _visual(hip, "cylinder", "body", (0.0, 0.0, 0.0), (0.5 * math.pi, 0.0, 0.0),
            radius=repr(1.5 * radius), length=repr(2 * (offset + radius)))
    femur_parent = frames.BASE_FRAME
    torso = params.torso
    if torso is not None:
        femur_parent = frames.TORSO_FRAME
        link = ET.SubElement(robot, "link", name=frames.TORSO_FRAME)
        _inertial(link, torso.mass, (torso.com, 0.0, 0.0), torso.inertia, "x")
        _visual(link, "box", "body", (0.5 * torso.length, 0.0, 0.0),
                size=_numbers((torso.length, 2 * (offset + radius), 2 * radius)))
        _joint(robot, TORSO_JOINT, "continuous", frames.BASE_FRAME, frames.TORSO_FRAME,
               axis=COUNTER_CLOCKWISE)
    for leg in (1, 2):
        _leg(robot, skeleton, leg, femur_parent, radius, offset)
    return robot


def urdf_text(params: BipedParams) -> str:
    """The design's URDF, an XML document (text)."""
    robot = urdf_tree(params)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
