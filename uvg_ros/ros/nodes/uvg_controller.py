"""uvg_controller: the UVG law (``uvg_ros.control.uvg.UvgController``) as a ROS 2 node.

Answers every ``/joint_states`` message with an ``/effort_command`` whose
``header.stamp`` echoes the state's stamp and whose ``state_seq`` counts the distinct
states this node has answered (0-based); a re-sent state (same stamp) gets the same
answer again. Publishes ``/controller_diagnostics`` every ``diagnostics_every``
updates (solve time, ``closed_form``). A state it cannot act on (names missing,
non-finite values) gets no answer, is counted and logged.
"""

from __future__ import annotations

import math
import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from uvg_ros_msgs.msg import ControllerDiagnostics, EffortCommand

from uvg_ros.control.uvg import UvgController, UvgLaw
from uvg_ros.errors import UvgError
from uvg_ros.gait.passive import passive_model
from uvg_ros.model import params as biped_params
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import MOTOR_NAMES
from uvg_ros.ros import topics
from uvg_ros.ros.node_params import UVG_CONTROLLER
from uvg_ros.ros.nodes import common
from uvg_ros.ros.nodes.common import EXIT_OK, StateReader, declare, qos

NAME = "uvg_controller"


class UvgControllerNode(Node):
    def __init__(self):
        super().__init__(NAME)
        v = self.values = declare(self, UVG_CONTROLLER)
        biped_file = common.data_file(NAME, v["biped_file"], "biped_file")
        self.model = BipedModel(biped_params.load(biped_file))
        self.controller = UvgController(UvgLaw(passive_model(self.model.params),
                                               math.radians(v["a_star_deg"])))
        self.read_state = StateReader(self.model)
        self.finished = False
        self.exit_code = EXIT_OK
        self.updates = 0
        self.answered = 0
        self.failures = 0
        self.last: tuple | None = None  # (stamp sec, nanosec, reply)
        self.pub_command = self.create_publisher(EffortCommand, topics.EFFORT_COMMAND.name,
                                                 qos(topics.EFFORT_COMMAND))
        self.pub_diag = self.create_publisher(ControllerDiagnostics, topics.DIAGNOSTICS.name,
                                              qos(topics.DIAGNOSTICS))
        self.create_subscription(JointState, topics.JOINT_STATES.name, self.on_joint_state,
                                 qos(topics.JOINT_STATES))
        self.get_logger().info(f"UVG at a* = {v['a_star_deg']:g} deg for "
                               f"{self.model.params.name}")

    def on_joint_state(self, msg: JointState):
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if self.last is not None and self.last[0] == stamp:
            self.pub_command.publish(self.last[1])  # a re-sent state: same answer
            return
        start = time.perf_counter()
        try:
            state = self.read_state(msg)
            tau = np.asarray(self.controller.torques(state), float)
            if tau.shape != (4,) or not np.all(np.isfinite(tau)):
                raise UvgError(f"UVG returned {tau!r}")
        except UvgError as err:
            self.failures += 1
            self.get_logger().error(f"no command for this state: {err}",
                                    throttle_duration_sec=1.0)
            self.publish_diagnostics(msg, time.perf_counter() - start, False, str(err))
            return
        reply = EffortCommand(state_seq=self.answered, name=list(MOTOR_NAMES),
                              effort=[float(x) for x in tau], controller="uvg")
        reply.header.stamp = msg.header.stamp
        self.pub_command.publish(reply)
        self.answered += 1
        self.last = (stamp, reply)
        self.publish_diagnostics(msg, time.perf_counter() - start, True, "closed_form")

    def publish_diagnostics(self, msg, solve_time: float, success: bool, status: str):
        self.updates += 1
        every = self.values["diagnostics_every"]
        if not every or self.updates % every:
            return
        diag = ControllerDiagnostics(controller="uvg", solve_time=float(solve_time),
                                     solver_status=status, success=success, cost=0.0,
                                     tracking_error=0.0, fallback_count=0,
                                     update_count=self.updates)
        diag.header.stamp = msg.header.stamp
        self.pub_diag.publish(diag)

    def close(self, reason: str, spin=None):
        self.get_logger().info(f"stopping ({reason}): {self.answered} states answered, "
                               f"{self.failures} without a command")


def main(args=None) -> int:
    return common.run(UvgControllerNode, NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
