"""Sensors and the state estimator (``uvg_ros.estimation``) on a real UVG walk: the
estimate is the truth with perfect sensors, honest about its error under noise, and the
sensor model delays and quantises as specified."""

from __future__ import annotations

import math

import design_support
import numpy as np
import pytest

from uvg_ros.cli.topt import _uvg_walk
from uvg_ros.errors import UvgError
from uvg_ros.estimation.estimator import EstimatorSettings, StateEstimator
from uvg_ros.estimation.sensors import Sensors, SensorSettings, ideal_reading

design, model = design_support.design, design_support.model

NOISY = SensorSettings(encoder_counts=16384, joint_angle_noise=1e-4, joint_rate_noise=0.05,
                       imu_angle_noise=2e-3, gyro_noise=0.02, gyro_bias=0.05, seed=1)


@pytest.fixture(scope="module")
def walk(model):
    """Six UVG steps at a* = -0.6 deg, sampled every control period (1 ms); at an
    impact the recording has the states before and after at one time: the sensors see
    the one after."""
    traj = _uvg_walk(model, math.radians(-0.6), 6).trajectory
    keep = np.flatnonzero(np.r_[np.diff(traj.t) > 0, True])
    return traj, keep


def estimate_walk(model, walk, sensors, settings=None):
    traj, keep = walk
    stance = int(traj.stance[0])
    est = StateEstimator(model, sensors, settings, stance=stance,
                         x0=model.contact_x0(traj.q[0], stance))
    read = Sensors(model, sensors)
    return [(i, est.update(read.read(traj.t[i], traj.q[i], traj.dq[i], int(traj.stance[i]))))
            for i in keep]


def test_perfect_sensors_give_the_true_state(model, walk):
    traj, _ = walk
    # no bias to learn: the estimator is told so (a bias prior of 0)
    exact = EstimatorSettings(bias_std=0.0, bias_walk=0.0)
    out = estimate_walk(model, walk, SensorSettings(), exact)
    assert len(traj.steps) == 6
    for i, e in out:
        assert e.stance == traj.stance[i]
        # 1e-6: the floor variance leaves ~1e-9; every absolute angle, rate and the
        # hip (carried across six stance changes by the feet's contact points)
        assert np.max(np.abs(e.q - traj.q[i])) < 1e-6, (i, e.q - traj.q[i])
        assert np.max(np.abs(e.dq - traj.dq[i])) < 1e-6, (i, e.dq - traj.dq[i])


def test_noisy_estimate_stays_within_its_own_error_bars(model, walk):
    traj, _ = walk
    out = estimate_walk(model, walk, NOISY)
    B = model.actuation
    pitch = np.array([(e.q[6] - traj.q[i][6], e.std["torso_pitch"]) for i, e in out])
    joints = np.array([np.abs(B.T @ (e.q - traj.q[i])) <= 3 * e.std["joint_angle"]
                       for i, e in out])
    torso_rate = np.array([e.dq[6] - traj.dq[i][6] for i, e in out])
    # within 3 standard deviations of the filter's own covariance: 99.7 % for Gaussian
    # errors; 98 % leaves room for the correlation of 4000 consecutive samples
    assert np.mean(np.abs(pitch[:, 0]) <= 3 * pitch[:, 1]) > 0.98
    assert joints.mean() > 0.98
    # better than the IMU alone: the pitch's RMS error a third of its noise or less,
    # the torso rate's below the gyro's
    assert np.sqrt(np.mean(pitch[:, 0] ** 2)) < NOISY.imu_angle_noise / 3
    assert np.sqrt(np.mean(torso_rate ** 2)) < NOISY.gyro_noise
    # the gyro's bias learnt to within 3 of its standard deviations
    last = out[-1][1]
    assert abs(last.gyro_bias - NOISY.gyro_bias) < 3 * last.std["gyro_bias"]
    assert last.std["gyro_bias"] < 0.1 * abs(NOISY.gyro_bias)  # known to 10 % of itself


def test_delay_returns_the_reading_k_periods_old(model, walk):
    traj, keep = walk
    sensors = Sensors(model, SensorSettings(delay_periods=3))
    seen = [sensors.read(traj.t[i], traj.q[i], traj.dq[i], int(traj.stance[i]))
            for i in keep[:10]]
    assert [r.t for r in seen] == [traj.t[keep[max(n - 3, 0)]] for n in range(10)]
    truth = ideal_reading(model, traj.t[keep[4]], traj.q[keep[4]], traj.dq[keep[4]],
                          int(traj.stance[keep[4]]))
    np.testing.assert_array_equal(seen[7].joint_angles, truth.joint_angles)


def test_encoders_read_whole_counts(model, walk):
    traj, keep = walk
    settings = SensorSettings(encoder_counts=4096)
    sensors = Sensors(model, settings)
    step = 2 * math.pi / 4096
    for i in keep[::50]:
        r = sensors.read(traj.t[i], traj.q[i], traj.dq[i], int(traj.stance[i]))
        counts = r.joint_angles / step
        np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
        true = model.actuation.T @ traj.q[i]
        assert np.max(np.abs(r.joint_angles - true)) <= step / 2 + 1e-12


@pytest.mark.parametrize("bad, named", [
    (SensorSettings(joint_rate_noise=-1.0), "joint_rate_noise"),
    (SensorSettings(gyro_bias=math.inf), "gyro_bias"),
    (SensorSettings(delay_periods=-1), "delay_periods"),
])
def test_bad_sensor_settings_are_named(model, bad, named):
    with pytest.raises(UvgError, match=named):
        Sensors(model, bad)


def test_readings_must_move_forward(model, walk):
    traj, keep = walk
    est = StateEstimator(model)
    r = ideal_reading(model, 1.0, traj.q[0], traj.dq[0], 1)
    first = est.update(r)
    # the same reading again (a resend) changes nothing; an older one is an error
    again = est.update(ideal_reading(model, 1.0, traj.q[5], traj.dq[5], 1))
    np.testing.assert_array_equal(again.q, first.q)
    with pytest.raises(UvgError, match="forward in time"):
        est.update(ideal_reading(model, 0.999, traj.q[0], traj.dq[0], 1))


def test_impact_opens_the_rates_so_a_smoothing_filter_follows_the_jump(model, walk):
    # A filter tuned to smooth hard (20 rad/s^2 of acceleration noise) would take tens
    # of periods to follow the impact's jump in the joint rates (0.7 rad/s behind in the
    # 5 ms after it); a stance change opens their variances, so it is back within 3
    # standard deviations of the rate noise at once.
    traj, keep = walk
    sensors = SensorSettings(joint_rate_noise=0.05, joint_angle_noise=1e-4, seed=2)
    out = estimate_walk(model, walk, sensors, EstimatorSettings(joint_accel=20.0))
    errors = np.array([np.abs(model.actuation.T @ (e.dq - traj.dq[i])) for i, e in out])
    times = traj.t[keep]
    for step in traj.steps:
        k = int(np.searchsorted(times, step.time))
        assert errors[k:k + 5].max() < 3 * sensors.joint_rate_noise, step.step
