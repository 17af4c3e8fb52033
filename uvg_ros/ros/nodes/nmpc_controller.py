"""nmpc_controller: NMPC tracking a TOPT trajectory (``uvg_ros.control.nmpc``) as a ROS 2 node.

Loads the trajectory file named by ``trajectory_file`` and refuses, at start-up with
one line, a file solved for other model parameters than ``biped_file``'s. Answers every
``/joint_states`` message with an ``/effort_command`` echoing the state's stamp, like
uvg_controller: a new NMPC solve every ``sample_time`` of sim time and right after each
heelstrike, the held torques in between (zero-order hold over Ts). A re-sent state
(same stamp) gets the same answer again.

Publishes ``/controller_diagnostics`` for every solve (every ``diagnostics_every``-th):
``solve_time`` (s, wall), ``solver_status`` (converged, max_iterations or
fallback:<why>), ``success`` (false for a fallback), ``cost`` (eq. 24 merit),
``tracking_error`` (max |angle error| to the reference at that state, rad),
``fallback_count`` and ``update_count`` (solves so far). A failed solve applies the
reference feedforward torque (the documented fallback of ``uvg_ros.control.nmpc``); torques
are always finite. A state it cannot act on gets no answer, is counted and logged.
"""

from __future__ import annotations

import math
import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from uvg_ros_msgs.msg import ControllerDiagnostics, EffortCommand

from uvg_ros.control.nmpc import NmpcController, settings_from
from uvg_ros.errors import UvgError
from uvg_ros.model import params as biped_params
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import MOTOR_NAMES
from uvg_ros.optim.trajectory_file import load as load_trajectory
from uvg_ros.ros import topics
from uvg_ros.ros.node_params import NMPC_CONTROLLER
from uvg_ros.ros.nodes import common
from uvg_ros.ros.nodes.common import EXIT_OK, StateReader, declare, qos

NAME = "nmpc_controller"


class NmpcControllerNode(Node):
    def __init__(self):
        super().__init__(NAME)
        v = self.values = declare(self, NMPC_CONTROLLER)
        biped_file = common.data_file(NAME, v["biped_file"], "biped_file")
        trajectory_file = common.data_file(NAME, v["trajectory_file"], "trajectory_file")
        params = biped_params.load(biped_file)
        self.model = BipedModel(params)
        reference = load_trajectory(trajectory_file, params)
        settings = settings_from(v)
        start = time.perf_counter()
        self.controller = NmpcController(self.model, reference, settings)
        self.read_state = StateReader(self.model)
        self.finished = False
        self.exit_code = EXIT_OK
        self.answered = 0
        self.failures = 0
        self.last: tuple | None = None  # (stamp, reply)
        self.pub_command = self.create_publisher(EffortCommand, topics.EFFORT_COMMAND.name,
                                                 qos(topics.EFFORT_COMMAND))
        self.pub_diag = self.create_publisher(ControllerDiagnostics, topics.DIAGNOSTICS.name,
                                              qos(topics.DIAGNOSTICS))
        self.create_subscription(JointState, topics.JOINT_STATES.name, self.on_joint_state,
                                 qos(topics.JOINT_STATES))
        self.get_logger().info(
            f"NMPC (p={settings.horizon}, m={settings.control_horizon}, "
            f"Ts={settings.sample_time:g} s) tracking {trajectory_file.name} "
            f"({reference.speed:.3f} m/s, T={reference.period:.3f} s) for {params.name}; "
            f"set up in {time.perf_counter() - start:.2f} s")

    def on_joint_state(self, msg: JointState):
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if self.last is not None and self.last[0] == stamp:
            self.pub_command.publish(self.last[1])  # a re-sent state: same answer
            return
        try:
            state = self.read_state(msg)
            update = self.controller.update(state)
            tau = np.asarray(update.tau, float)
            if tau.shape != (4,) or not np.all(np.isfinite(tau)):
                raise UvgError(f"NMPC returned {tau!r}")
        except UvgError as err:
            self.failures += 1
            self.get_logger().error(f"no command for this state: {err}",
                                    throttle_duration_sec=1.0)
            return
        reply = EffortCommand(state_seq=self.answered, name=list(MOTOR_NAMES),
                              effort=[float(x) for x in tau], controller="nmpc")
        reply.header.stamp = msg.header.stamp
        self.pub_command.publish(reply)
        self.answered += 1
        self.last = (stamp, reply)
        if update.solved:
            self.publish_diagnostics(msg, update)

    def publish_diagnostics(self, msg, update):
        every = self.values["diagnostics_every"]
        c = self.controller
        if not every or c.updates % every:
            return
        cost = update.cost if math.isfinite(update.cost) else 0.0
        error = math.radians(update.angle_error_deg) \
            if math.isfinite(update.angle_error_deg) else 0.0
        diag = ControllerDiagnostics(controller="nmpc", solve_time=float(update.solve_time),
                                     solver_status=update.status,
                                     success=not update.fallback, cost=float(cost),
                                     tracking_error=float(error),
                                     fallback_count=int(c.fallbacks),
                                     update_count=int(c.updates))
        diag.header.stamp = msg.header.stamp
        self.pub_diag.publish(diag)

    def close(self, reason: str, spin=None):
        s = self.controller.summary()
        self.get_logger().info(
            f"stopping ({reason}): {self.answered} states answered, {self.failures} "
            f"without a command; {s['updates']} NMPC solves, {s['fallbacks']} fallbacks, "
            f"solve time median {1e3 * s['solve_time_median_s']:.2f} ms, p99 "
            f"{1e3 * s['solve_time_p99_s']:.2f} ms (Ts {1e3 * s['sample_time_s']:g} ms), "
            f"max tracking error {s['max_tracking_error_deg']:.3f} deg")


def main(args=None) -> int:
    return common.run(NmpcControllerNode, NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
