"""Support for the launch-free graph tests (test_nodes_graph.py): a walking scenario
and a stand-in controller node.

Scenario: the compass gait (config/compass_gait.yaml, rigid knees) on level ground,
started on its period-one passive gait of the -3 deg slope, driven by the UVG law for
a* = -3 deg, so it walks on level ground as it does passively on the slope (the
fixed point is unstable, |eig| 4.3, but stays within 1e-9 of the cycle for the few
steps a test takes). ``uvg_ros.control.uvg.UvgLaw`` cannot be built for rigid knees yet (its
stance Jacobian has two extra knee-lock columns), so this module carries the same
closed form restricted to the two rolling-constraint columns,
``u0 = Gamma - J[:, :2] Gamma[x_h, y_h]``, as a library-style controller and as a
node; the product ``uvg_controller`` node is exercised on a kneed design elsewhere.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
COMPASS = REPO / "config" / "compass_gait.yaml"
A_STAR_DEG = -3.0
#: Section state of the compass gait's passive fixed point on -3 deg (uvg_ros.gait,
#: residual 1.6e-13): [th1f, th1k, th2f, th2k, rates...], leg 1 in stance.
GAIT_Z = [0.2570354169014327, 0.0, -0.2570354169014339, 0.0,
          -1.2105718423984468, 0.0, -0.7124888247007342, 0.0]


def compass_scenario():
    """(model, q0, dq0, stance) of the compass-gait scenario."""
    from uvg_ros.model import params
    from uvg_ros.model.equations import BipedModel

    model = BipedModel(params.load(COMPASS))
    q0, dq0 = model.state_from_reduced(np.array(GAIT_Z), 1)
    return model, q0, dq0, 1


class RigidKneeUvg:
    """UVG torques (4,) for a rigid-knee design; library controller interface."""

    name = "uvg"

    def __init__(self, model, a_star: float, period: float):
        self.model, self.a_star, self.period = model, float(a_star), float(period)

    def torques(self, state) -> np.ndarray:
        m = self.model
        gamma = m.gravity(state.q, 0.0) - m.gravity(state.q, self.a_star)
        u0 = gamma - m.jacobian(state.q, state.stance)[:, :2] @ gamma[:2]
        return u0[2:6]


def controller_main(args=None) -> int:
    """A stand-in controller node answering /joint_states with RigidKneeUvg.

    With UVG_TEST_BAD_COMMANDS=1 in the environment it first sends, for every state,
    a command with the wrong names and one with a NaN, and scales the good one by 100
    (beyond any sensible torque limit): the simulator's rejections and limits at work."""
    import os

    bad = os.environ.get("UVG_TEST_BAD_COMMANDS") == "1"
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from uvg_ros_msgs.msg import EffortCommand

    from uvg_ros.model.names import MOTOR_NAMES
    from uvg_ros.ros import topics
    from uvg_ros.ros.nodes import common

    class Controller(Node):
        def __init__(self):
            super().__init__("test_controller")
            model = compass_scenario()[0]
            self.law = RigidKneeUvg(model, math.radians(A_STAR_DEG), 0.0)
            self.read = common.StateReader(model)
            self.finished, self.exit_code, self.count, self.last = False, 0, 0, None
            self.pub = self.create_publisher(EffortCommand, topics.EFFORT_COMMAND.name,
                                             common.qos(topics.EFFORT_COMMAND))
            self.create_subscription(JointState, topics.JOINT_STATES.name, self.on_state,
                                     common.qos(topics.JOINT_STATES))

        def on_state(self, msg):
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            if self.last is not None and self.last[0] == key:
                self.pub.publish(self.last[1])
                return
            tau = self.law.torques(self.read(msg))
            if bad:
                for names, efforts in ((["a", "b", "c", "d"], [0.0] * 4),
                                       (list(MOTOR_NAMES), [math.nan] * 4)):
                    wrong = EffortCommand(name=names, effort=efforts, controller="bad")
                    wrong.header.stamp = msg.header.stamp
                    self.pub.publish(wrong)
                tau = 100.0 * tau
            reply = EffortCommand(state_seq=self.count, name=list(MOTOR_NAMES),
                                  effort=[float(x) for x in tau], controller="test_uvg")
            reply.header.stamp = msg.header.stamp
            self.pub.publish(reply)
            self.count += 1
            self.last = (key, reply)

        def close(self, reason, spin=None):
            pass

    return common.run(Controller, "test_controller", args)


if __name__ == "__main__":
    sys.exit(controller_main())
