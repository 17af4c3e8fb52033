"""The robot's sensors on the wire: ``estimation.sensors.SensorReading`` to and from
the three messages of the hardware profile, one stamp for the three.

* ``sensor_msgs/JointState`` (``/sensors/joint_encoders``): the four motor joints in
  ``MOTOR_NAMES`` order, position (the encoder's angle: hip motors femur minus torso,
  knees their flexion) and velocity (the drive's rate), rad and rad/s;
* ``sensor_msgs/Imu`` (``/sensors/imu``) on the torso: ``orientation`` the torso's pitch
  as ``/tf`` turns the torso frame (``model.frames.quaternion``: about -y), its angular
  velocity about the torso frame's -y (so ``angular_velocity.y = -gyro rate``); the
  accelerometer is not modelled, so ``linear_acceleration_covariance[0] = -1``, REP 145's
  "no estimate" mark;
* ``uvg_ros_msgs/FootContacts`` (``/sensors/foot_contacts``): each foot's switch.

``reading_from`` refuses messages that do not fit (names, lengths, non-finite values,
a quaternion that is not a pitch) with a one-line ``UvgError``; nothing here needs a
running graph.
"""

from __future__ import annotations

import math

import numpy as np
from sensor_msgs.msg import Imu, JointState
from uvg_ros_msgs.msg import FootContacts

from uvg_ros.errors import UvgError
from uvg_ros.estimation.sensors import SensorReading
from uvg_ros.model.frames import TORSO_FRAME, foot_frame, quaternion
from uvg_ros.model.names import MOTOR_NAMES

FEET = (foot_frame(1), foot_frame(2))
#: A quaternion whose x and z exceed this is not a rotation about y (unit quaternion).
PITCH_ONLY_TOLERANCE = 1e-9


def messages(reading: SensorReading, stamp, frame: str = TORSO_FRAME):
    """(JointState, Imu, FootContacts) of ``reading``, each stamped ``stamp``."""
    joints = JointState(name=list(MOTOR_NAMES), position=[float(v) for v in reading.joint_angles],
                        velocity=[float(v) for v in reading.joint_rates])
    imu = Imu()
    imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = \
        quaternion(reading.imu_pitch)
    imu.angular_velocity.y = -float(reading.gyro_rate)
    imu.linear_acceleration_covariance[0] = -1.0
    imu.header.frame_id = frame
    contacts = FootContacts(name=list(FEET), contact=[bool(c) for c in reading.contact])
    for msg in (joints, imu, contacts):
        msg.header.stamp = stamp
    return joints, imu, contacts


def _pitch(imu: Imu) -> float:
    o = imu.orientation
    if max(abs(o.x), abs(o.z)) > PITCH_ONLY_TOLERANCE:
        raise UvgError(f"imu orientation ({o.x:g}, {o.y:g}, {o.z:g}, {o.w:g}) is not a "
                       "rotation about the walking plane's normal (y)")
    return 2.0 * math.atan2(-o.y, o.w)


def reading_from(t: float, joints: JointState, imu: Imu, contacts: FootContacts
                 ) -> SensorReading:
    """The reading in three messages of one instant ``t`` (s)."""
    if list(joints.name) != list(MOTOR_NAMES):
        raise UvgError(f"joint encoders must name {', '.join(MOTOR_NAMES)} in that order "
                       f"(got {', '.join(joints.name) or 'none'})")
    angles, rates = np.asarray(joints.position, float), np.asarray(joints.velocity, float)
    if angles.shape != (4,) or rates.shape != (4,):
        raise UvgError(f"joint encoders need 4 positions and 4 velocities (got "
                       f"{angles.size} and {rates.size})")
    pitch, gyro = _pitch(imu), -float(imu.angular_velocity.y)
    if not (np.all(np.isfinite(angles)) and np.all(np.isfinite(rates))
            and math.isfinite(pitch) and math.isfinite(gyro)):
        raise UvgError("a sensor reading is not finite")
    if list(contacts.name) != list(FEET) or len(contacts.contact) != 2:
        raise UvgError(f"foot contacts must name {', '.join(FEET)} (got "
                       f"{', '.join(contacts.name) or 'none'})")
    return SensorReading(float(t), angles, rates, pitch, gyro,
                         (bool(contacts.contact[0]), bool(contacts.contact[1])))
