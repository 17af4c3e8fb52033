"""The hardware profile's sensor messages (``ros.sensor_wire``): a reading survives the
wire (CDR included) exactly, the IMU's orientation is the torso's /tf rotation, and a
message that does not fit is refused by name."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message

from uvg_ros.errors import UvgError
from uvg_ros.estimation.sensors import SensorReading
from uvg_ros.model.frames import quaternion
from uvg_ros.ros import sensor_wire

READING = SensorReading(1.25, np.array([0.1, -0.002, -0.3, 0.8]),
                        np.array([1.5, -0.25, 0.0, 3.0]), -1.3737, 0.42, (False, True))


def round_trip(msgs):
    return [deserialize_message(serialize_message(m), type(m)) for m in msgs]


def test_reading_survives_the_wire():
    msgs = round_trip(sensor_wire.messages(READING, Time(sec=1, nanosec=250_000_000)))
    back = sensor_wire.reading_from(1.25, *msgs)
    np.testing.assert_array_equal(back.joint_angles, READING.joint_angles)
    np.testing.assert_array_equal(back.joint_rates, READING.joint_rates)
    assert back.imu_pitch == pytest.approx(READING.imu_pitch, abs=1e-15)
    assert back.gyro_rate == READING.gyro_rate and back.contact == READING.contact
    assert all(m.header.stamp.nanosec == 250_000_000 for m in msgs)


def test_imu_orientation_is_the_torso_frames_rotation():
    _, imu, _ = sensor_wire.messages(READING, Time())
    o = imu.orientation
    assert (o.x, o.y, o.z, o.w) == quaternion(READING.imu_pitch)
    # the torso turns about -y: its rate reads on the gyro's y with the opposite sign
    assert imu.angular_velocity.y == -READING.gyro_rate
    assert imu.linear_acceleration_covariance[0] == -1.0  # no accelerometer modelled
    # pitches past +-90 deg (the torso hangs at -79 deg) come back unwrapped
    for pitch in (-3.0, -1.6, 0.0, 2.5):
        reading = SensorReading(0.0, READING.joint_angles, READING.joint_rates, pitch, 0.0,
                                (True, False))
        assert sensor_wire.reading_from(0.0, *sensor_wire.messages(reading, Time())
                                        ).imu_pitch == pytest.approx(pitch, abs=1e-12)


def test_messages_that_do_not_fit_are_refused():
    joints, imu, contacts = sensor_wire.messages(READING, Time())
    joints.name = ["a", "b", "c", "d"]
    with pytest.raises(UvgError, match="joint encoders must name"):
        sensor_wire.reading_from(0.0, joints, imu, contacts)
    joints, imu, contacts = sensor_wire.messages(READING, Time())
    imu.orientation.x = 0.1
    with pytest.raises(UvgError, match="not a rotation about"):
        sensor_wire.reading_from(0.0, joints, imu, contacts)
    joints, imu, contacts = sensor_wire.messages(READING, Time())
    joints.velocity = [math.nan] * 4
    with pytest.raises(UvgError, match="not finite"):
        sensor_wire.reading_from(0.0, joints, imu, contacts)
    joints, imu, contacts = sensor_wire.messages(READING, Time())
    contacts.contact = [True]
    with pytest.raises(UvgError, match="foot contacts"):
        sensor_wire.reading_from(0.0, joints, imu, contacts)
