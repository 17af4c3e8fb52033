"""Controllers run as on the robot (``control.robot_io``): through sensors and the
estimator, and through saturating, lagging motors. Nothing added is nothing changed;
the lag and the limit act exactly as specified."""

from __future__ import annotations

import design_support
import numpy as np
import pytest

from uvg_ros.control.robot_io import Motors, MotorSettings, Sensed
from uvg_ros.errors import UvgError
from uvg_ros.estimation.estimator import EstimatorSettings
from uvg_ros.estimation.sensors import SensorSettings
from uvg_ros.gait.walk import walk
from uvg_ros.sim.controller import State

design, model = design_support.design, design_support.model
STEPS = 6


@pytest.fixture(scope="module")
def uvg(model):
    setup = design_support.uvg_reference_setup(model)
    return setup, walk(model, setup.controller(), setup.initial, STEPS)


def test_ideal_motors_are_the_nominal_walk_bit_for_bit(model, uvg):
    setup, nominal = uvg
    traj = walk(model, Motors(setup.controller(), MotorSettings()), setup.initial, STEPS)
    np.testing.assert_array_equal(traj.q, nominal.q)
    np.testing.assert_array_equal(traj.tau, nominal.tau)


def test_perfect_sensors_walk_the_nominal_walk(model, uvg):
    setup, nominal = uvg
    q0, _, stance = setup.initial
    sensed = Sensed(setup.controller(), model, SensorSettings(),
                    EstimatorSettings(bias_std=0.0, bias_walk=0.0), stance,
                    model.contact_x0(q0, stance))
    traj = walk(model, sensed, setup.initial, STEPS)
    assert traj.steps_completed == STEPS and len(traj.t) == len(nominal.t)
    # the estimate is the truth to ~1e-9 (test_estimation); the closed loop stays there
    np.testing.assert_allclose(traj.q, nominal.q, atol=1e-9)


def test_uvg_walks_on_noisy_sensors(model, uvg):
    # UVG's law is a function of the configuration (the torso damping aside), which the
    # encoders and the IMU give to a few mrad: it walks on, at its nominal cost
    setup, nominal = uvg
    q0, _, stance = setup.initial
    noisy = SensorSettings(encoder_counts=16384, joint_angle_noise=1e-4,
                           joint_rate_noise=0.05, imu_angle_noise=2e-3, gyro_noise=0.02,
                           gyro_bias=0.05, seed=1)
    seen = Seen(setup.controller())
    traj = walk(model, Sensed(seen, model, noisy, None, stance,
                              model.contact_x0(q0, stance)), setup.initial, STEPS)
    assert traj.failure is None and traj.steps_completed == STEPS
    assert traj.q[-1, 0] == pytest.approx(nominal.q[-1, 0], abs=1e-3)
    # and the law saw the estimate, not the truth: off by about the sensors' noise
    torso = np.array([s.q[6] for s in seen.states])
    truth = np.interp([s.t for s in seen.states], traj.t, traj.q[:, 6])
    assert 1e-5 < np.sqrt(np.mean((torso - truth) ** 2)) < noisy.imu_angle_noise


class Seen:
    """A controller that records the states it is given."""

    def __init__(self, inner):
        self.inner, self.period, self.states = inner, inner.period, []

    def torques(self, state):
        self.states.append(state)
        return self.inner.torques(state)


class Constant:
    period = 0.001

    def __init__(self, values):
        self.values = np.asarray(values, float)

    def torques(self, state):
        return self.values


def test_lag_follows_a_step_as_a_first_order_motor():
    motors = Motors(Constant([0.0] * 4), MotorSettings(lag_s=0.01))
    state = State(0.0, np.zeros(7), np.zeros(7), 1)
    assert np.all(motors.torques(state) == 0.0)  # starts at the first command
    motors.inner = Constant([2.0, -2.0, 0.0, 1.0])
    got = np.array([motors.torques(state) for _ in range(30)])
    k = np.arange(1, 31)[:, None]
    expected = np.array([2.0, -2.0, 0.0, 1.0]) * (1 - np.exp(-k * 0.001 / 0.01))
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)


def test_limit_saturates_each_motor():
    motors = Motors(Constant([7.0, -9.0, 3.0, -1.0]), MotorSettings(torque_limit=5.0))
    got = motors.torques(State(0.0, np.zeros(7), np.zeros(7), 1))
    np.testing.assert_array_equal(got, [5.0, -5.0, 3.0, -1.0])


@pytest.mark.parametrize("settings, named", [
    (MotorSettings(torque_limit=0.0), "torque_limit"), (MotorSettings(lag_s=-1.0), "lag_s"),
])
def test_bad_motor_settings_are_named(settings, named):
    with pytest.raises(UvgError, match=named):
        Motors(Constant([0.0] * 4), settings)
