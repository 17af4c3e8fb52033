"""state_estimator: the full state from a robot's sensors (biped_sim's hardware profile,
or a robot's drivers), for the controllers, which stay as they are.

It joins the three sensor messages of one instant by their stamp
(``/sensors/joint_encoders``, ``/sensors/imu``, ``/sensors/foot_contacts``; read by
``ros.sensor_wire``), feeds the reading to the library's ``StateEstimator`` (Kalman
filters on the joints and the torso, the stance foot from the switches;
``uvg_ros.estimation.estimator``) and publishes the estimate on ``/biped_state`` with the
sensors' stamp, so the controller's reply echoes it and the simulator (or the robot's
driver) matches it to the state it sent. A reading sent again (the same stamp) gets its
estimate again, unchanged. The estimator weighs the sensors by the same ``sensor_*``
parameters the simulator reads them with (a run file's ``/**`` section sets both).

A message that does not fit (names, lengths, non-finite values) is ignored, counted
and logged: no state is published for that instant, and the loop's watchdog sees it.
"""

from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from uvg_ros_msgs.msg import BipedState, FootContacts

from uvg_ros.errors import UvgError
from uvg_ros.estimation.estimator import EstimatorSettings, StateEstimator
from uvg_ros.model import params as biped_params
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import coordinate_names
from uvg_ros.ros import sensor_wire, topics
from uvg_ros.ros.node_params import ESTIMATOR, STATE_ESTIMATOR
from uvg_ros.ros.node_settings import sensor_settings_from
from uvg_ros.ros.nodes import parameters, process
from uvg_ros.ros.nodes.common import EXIT_OK, from_time, publisher, qos
from uvg_ros.ros.nodes.parameters import declare

#: Readings waiting for their other messages, by stamp: more than this and the oldest
#: instants are dropped (a message lost on the way never completes its instant).
PENDING_MAX = 16
KINDS = ("joints", "imu", "contacts")


class StateEstimatorNode(Node):
    NAME = ESTIMATOR

    def __init__(self):
        super().__init__(self.NAME)
        v = self.values = declare(self, STATE_ESTIMATOR)
        params = biped_params.load(parameters.data_file(self.NAME, v["biped_file"],
                                                        "biped_file"))
        self.model = BipedModel(params)
        self.sensor_settings = sensor_settings_from(v)
        self.settings = EstimatorSettings(
            joint_accel=v["estimator_joint_accel"], torso_accel=v["estimator_torso_accel"],
            bias_walk=v["estimator_bias_walk"], bias_std=v["estimator_bias_std"]).check()
        self.estimator: StateEstimator | None = None  # made at the first reading
        self.pending: dict[int, dict] = {}  # stamp ns -> {kind: message}
        self.published = self.rejected = 0
        self.finished = False
        self.exit_code = EXIT_OK
        self.template = BipedState(name=list(coordinate_names(self.model.n)))
        self.template.header.frame_id = topics.FIXED_FRAME
        self.pub_state = publisher(self, BipedState, topics.BIPED_STATE)
        self.wait_for = parameters.parse_wait_for(self.NAME, v["wait_for_subscribers"],
                                                  (self.pub_state,))
        self.wait_timer = self.create_timer(0.02, self.subscribe_when_ready)
        self.subscribe_when_ready()

    def subscribe_when_ready(self):
        """Subscribe to the sensors once the controller listens to /biped_state, so the
        simulator's wait for sensor subscribers waits for the controller too."""
        if self.wait_timer is None or not parameters.subscribers_ready(self.wait_for):
            return
        self.destroy_timer(self.wait_timer)
        self.wait_timer = None
        for kind, msg_type, topic in zip(KINDS, (JointState, Imu, FootContacts),
                                         topics.SENSORS, strict=True):
            self.create_subscription(msg_type, topic.name,
                                     lambda msg, kind=kind: self.on_sensor(kind, msg),
                                     qos(topic))

    def on_sensor(self, kind: str, msg):
        stamp = from_time(msg.header.stamp)
        parts = self.pending.setdefault(stamp, {})
        parts[kind] = msg
        if len(parts) == len(KINDS):
            del self.pending[stamp]
            self.estimate(stamp, parts)
        while len(self.pending) > PENDING_MAX:
            self.pending.pop(min(self.pending))

    def estimate(self, stamp: int, parts: dict):
        try:
            reading = sensor_wire.reading_from(stamp * 1e-9, parts["joints"], parts["imu"],
                                               parts["contacts"])
            if self.estimator is None:
                stance = 1 if reading.contact[0] or not reading.contact[1] else 2
                self.estimator = StateEstimator(self.model, self.sensor_settings,
                                                self.settings, stance=stance)
            est = self.estimator.update(reading)
        except UvgError as err:
            self.rejected += 1
            self.get_logger().error(f"ignoring a sensor reading: {err}",
                                    throttle_duration_sec=1.0)
            return
        msg = self.template
        again = msg.header.stamp == parts["joints"].header.stamp and self.published > 0
        msg.header.stamp = parts["joints"].header.stamp
        msg.seq = self.published - 1 if again else self.published
        msg.stance_leg = int(est.stance)
        msg.position = [float(x) for x in est.q]
        msg.velocity = [float(x) for x in est.dq]
        self.pub_state.publish(msg)
        self.published += 0 if again else 1

    def close(self, reason: str, spin=None):
        self.get_logger().info(f"stopping ({reason}): {self.published} states estimated, "
                               f"{self.rejected} readings ignored")


def main(args=None) -> int:
    return process.run(StateEstimatorNode, StateEstimatorNode.NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
