"""One vocabulary for coordinates, motors and state slices, used by the whole stack.

Full coordinates ``q`` (and ``dq``), the order of ``BipedModel``'s equations::

    index  0      1      2         3          4         5          6
    name   hip_x  hip_y  leg1_hip  leg1_knee  leg2_hip  leg2_knee  torso (active biped)
    unit   m      m      rad       rad        rad       rad        rad

``leg{j}_hip`` is femur j's absolute angle, ``leg{j}_knee`` the knee flexion of leg j
(relative, >= 0 off the kneecap), ``torso`` the torso angle from the horizontal.
Minimal single-stance state ``z = [q[2:], dq[2:]]``: the joint angles, then their rates
(the hip follows from the stance foot's rolling constraint).

Motor names are the names of the coordinates the four motors drive, in
``BipedModel.actuation`` column order; they travel in ``EffortCommand.name`` and key
the torques of walk reports, TOPT inputs and NMPC alike. A hip motor acts between torso
and femur j (reaction on the torso, eq. 13); a knee motor between femur j and tibia j.
"""

from __future__ import annotations

#: Names of the full coordinates q, in order (the torso entry exists on the active biped).
COORDINATES = ("hip_x", "hip_y", "leg1_hip", "leg1_knee", "leg2_hip", "leg2_knee", "torso")
#: Motor names, in actuation column order (leg 1 hip, leg 1 knee, leg 2 hip, leg 2 knee).
MOTOR_NAMES = COORDINATES[2:6]

#: Hip position (x_h, y_h) in q.
HIP = slice(0, 2)
#: The joint angles in q: the minimal coordinates.
JOINTS = slice(2, None)
#: Indices of the knee angles in q.
KNEES = (3, 5)
#: Index of the torso angle in q (active biped only).
TORSO = 6


def coordinate_names(n: int) -> tuple[str, ...]:
    """Names of the n full coordinates (6: passive biped, 7: with torso)."""
    return COORDINATES[:n]


def leg_joints(leg: int) -> tuple[int, int]:
    """(femur, knee) indices of leg 1 or 2 in q."""
    return (2, 3) if leg == 1 else (4, 5)


def other_leg(leg: int) -> int:
    return 3 - leg


def angles(z):
    """The joint angles of a minimal state z = [angles, rates]."""
    return z[: len(z) // 2]


def rates(z):
    """The joint rates of a minimal state z = [angles, rates]."""
    return z[len(z) // 2:]


#: Indices of the hip's x and y in q.
HIP_X, HIP_Y = 0, 1


def angle_index(coordinate: int) -> int:
    """Position of joint coordinate ``coordinate`` (its index in q) among a minimal state's
    angles, which are z's first entries (its rate sits ``n_angles`` further on)."""
    return coordinate - JOINTS.start


#: Components of the event vector ``BipedModel.events[leg](q)`` (= ``events_z[leg](z)``)
#: of stance leg ``leg``, in order: the swing foot's lowest point above the ground (m),
#: that point's x ahead of the stance foot's contact (m), the hip height (m), the stance
#: knee flexion (rad), the stance foot's ground-normal angle beta (rad, tibia frame).
EVENTS = ("swing_height", "swing_ahead", "hip_height", "stance_knee", "stance_normal")
SWING_HEIGHT, SWING_AHEAD, HIP_HEIGHT, STANCE_KNEE, STANCE_NORMAL = range(len(EVENTS))
