"""Link frames of the biped in 3-D, from the model's own kinematics (NumPy), for /tf.

The model is planar; ROS tools are 3-D (REP 103: x forward, y left, z up). The model's
ground frame (x along the ground in the walking direction, y its normal) is the x-z
plane of the fixed frame ``odom``: a model point ``(x, y)`` is ``(x, 0, y)``. The
model's counter-clockwise angles turn +x towards +z, which is a rotation about **-y**
(the model's out-of-plane axis x × y is -y): a link at model angle ``theta`` has the
quaternion ``(x, y, z, w) = (0, -sin(theta/2), 0, cos(theta/2))``, a pitch of
``-theta``. Every frame keeps y = 0 (the legs share the plane; the URDF draws them apart).
On a slope ``odom`` is the slope's ground frame; the ROS stack walks on level ground.

The tree, each frame's origin and orientation (model angles, ``params.py``'s symbols)::

    odom -> hip          at (x_h, 0, y_h), odom's axes (the floating base, /base_pose)
    hip -> torso         at the hip, turned by th_c: local +x points along the torso
    torso -> femur_j     at the hip, turned by th_jf - th_c (the hip motor's angle)
    femur_j -> tibia_j   at the four-bar's tibia origin (``FourBar.tibia_origin``, femur
                         frame), turned by -th_jk (the tibia angle is th_jf - th_jk)
    tibia_j -> foot_j    fixed: at the sole (below), the tibia's axes

Without a torso (the passive biped) the femurs hang from ``hip``, turned by th_jf.
Femurs and tibias are the model's link frames: origin at the proximal end, the link
along local -z (the model's local -y). The femurs hang from the torso because the hip
motors act between torso and femur: each joint of the tree is then one entry of
/joint_states (``ros.topics.joint_view``: hip = femur minus torso, knee = flexion,
torso = th_c), so a URDF of this tree (``urdf.py``) and those joint values give the
same frames, pin knees exactly (a four-bar's tibia origin moves; /tf carries it).

The foot frame ``foot_j`` sits at the **sole**: the contour point whose outward normal
is the tibia's -y (clamped to the contour's normal range, as the model clamps its lowest
point), i.e. the point that touches level ground when the tibia stands vertical. It is
rigid with the tibia; the lowest point itself slides along the contour as the foot
rolls, so it is not a frame (``lowest_point_in_tibia`` gives it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from uvg_ros.model.foot import Foot
from uvg_ros.model.fourbar import FourBar
from uvg_ros.model.names import HIP_X, HIP_Y, TORSO, leg_joints
from uvg_ros.model.params import BipedParams

#: The fixed frame (REP 105's ``odom``): the model's ground frame.
FIXED_FRAME = "odom"
#: The floating base: the hip point, with the fixed frame's axes.
BASE_FRAME = "hip"
#: The torso's frame (active biped only).
TORSO_FRAME = "torso"


def femur_frame(leg: int) -> str:
    return f"femur_{leg}"


def tibia_frame(leg: int) -> str:
    return f"tibia_{leg}"


def foot_frame(leg: int) -> str:
    return f"foot_{leg}"


class Transform(NamedTuple):
    """One edge of the tree, as geometry_msgs/TransformStamped holds it: ``child``'s
    origin in ``parent`` (m, x y z) and its orientation (unit quaternion, x y z w)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


def point_3d(p) -> tuple[float, float, float]:
    """A model point (x, y) in 3-D: (x, 0, y)."""
    return (float(p[0]), 0.0, float(p[1]))


def quaternion(theta: float) -> tuple[float, float, float, float]:
    """The model rotation ``theta`` (rad, counter-clockwise) as a quaternion (x, y, z, w):
    about -y by ``theta``."""
    half = 0.5 * float(theta)
    return (0.0, -math.sin(half), 0.0, math.cos(half))


class Kinematics(Protocol):
    """What the frames need of a design: a ``Skeleton`` or a ``BipedModel``."""

    @property
    def params(self) -> BipedParams: ...

    @property
    def knee(self) -> FourBar: ...

    @property
    def foot(self) -> Foot: ...


@dataclass(frozen=True)
class Skeleton:
    """A design's parameters with its four-bar and foot, without ``BipedModel``'s
    symbolic derivation (the URDF command's; a node that has the model passes that)."""

    params: BipedParams
    knee: FourBar
    foot: Foot

    @classmethod
    def from_params(cls, params: BipedParams) -> Skeleton:
        return cls(params, FourBar.from_params(params), Foot.from_params(params.foot))


def _clamped(foot: Foot, beta: float) -> float:
    lo, hi = foot.beta_range
    return min(max(beta, lo), hi)


def sole(skeleton: Kinematics) -> tuple[float, float]:
    """The foot frame's origin in the tibia frame (model x, y; m): the contour point with
    outward normal along the tibia's -y, clamped to the contour's normal range."""
    x, y = skeleton.foot.contact_point(_clamped(skeleton.foot, -0.5 * math.pi))
    return (float(x), float(y))


def lowest_point_in_tibia(skeleton: Kinematics, tibia_angle: float) -> tuple[float, float]:
    """The foot's lowest point (tibia frame, m) for a tibia at absolute ``tibia_angle``:
    the contour point with outward normal straight down, as ``BipedModel.foot_point``."""
    x, y = skeleton.foot.contact_point(_clamped(skeleton.foot, -0.5 * math.pi - tibia_angle))
    return (float(x), float(y))


def tree(has_torso: bool) -> list[tuple[str, str]]:
    """(parent, child) of every edge, in ``link_transforms`` order."""
    edges = [(FIXED_FRAME, BASE_FRAME)]
    femur_parent = BASE_FRAME
    if has_torso:
        edges.append((BASE_FRAME, TORSO_FRAME))
        femur_parent = TORSO_FRAME
    for leg in (1, 2):
        edges += [(femur_parent, femur_frame(leg)), (femur_frame(leg), tibia_frame(leg)),
                  (tibia_frame(leg), foot_frame(leg))]
    return edges


def link_transforms(skeleton: Kinematics, q) -> list[Transform]:
    """Every edge of the tree at configuration ``q`` (full coordinates), ``tree`` order.
    ``skeleton``: a ``Skeleton`` or a ``BipedModel``."""
    q = np.asarray(q, float)
    has_torso = skeleton.params.torso is not None
    # the base keeps odom's orientation: the femur and torso angles are absolute
    base_angle = float(q[TORSO]) if has_torso else 0.0
    femur_parent = TORSO_FRAME if has_torso else BASE_FRAME
    origin = (0.0, 0.0, 0.0)
    out = [Transform(FIXED_FRAME, BASE_FRAME, point_3d(q[[HIP_X, HIP_Y]]), quaternion(0.0))]
    if has_torso:
        out.append(Transform(BASE_FRAME, TORSO_FRAME, origin, quaternion(base_angle)))
    foot_origin = point_3d(sole(skeleton))
    for leg in (1, 2):
        f, k = leg_joints(leg)
        out.append(Transform(femur_parent, femur_frame(leg), origin,
                             quaternion(q[f] - base_angle)))
        out.append(Transform(femur_frame(leg), tibia_frame(leg),
                             point_3d(skeleton.knee.tibia_origin(q[k], np)),
                             quaternion(-q[k])))
        out.append(Transform(tibia_frame(leg), foot_frame(leg), foot_origin, quaternion(0.0)))
    return out
