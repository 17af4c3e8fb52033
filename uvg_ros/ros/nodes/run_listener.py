"""run_listener: the node of ``uvg-ros run`` itself (``uvg_ros.ros.launcher``).

It listens, in the run's domain and in a context of its own (the launcher's process
keeps its signal handlers), to ``/sim_status`` (the final status), ``/cot_report``
(the last report) and ``/gait_events`` (heelstrike count and step periods), and hands
each message to the run it watches. Not a console script: the launcher spins it.
"""

from __future__ import annotations

import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from uvg_ros_msgs.msg import CotReport, GaitEvent, SimStatus

from uvg_ros.ros import topics
from uvg_ros.ros.nodes.common import qos

NAME = "uvg_ros_run"


class RunListener(Node):
    """Fills ``run.status`` (last SimStatus), ``run.report`` (last CotReport),
    ``run.heelstrikes`` (count) and ``run.step_periods`` ({step index: period s})."""

    def __init__(self, domain: int, run):
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        super().__init__(NAME, context=context)
        self.run = run
        self.spinner = SingleThreadedExecutor(context=context)
        self.spinner.add_node(self)
        self.create_subscription(SimStatus, topics.SIM_STATUS.name, self.on_sim_status,
                                 qos(topics.SIM_STATUS))
        self.create_subscription(CotReport, topics.COT_REPORT.name, self.on_cot_report,
                                 qos(topics.COT_REPORT))
        self.create_subscription(GaitEvent, topics.GAIT_EVENTS.name, self.on_gait_event,
                                 qos(topics.GAIT_EVENTS))

    def on_sim_status(self, msg: SimStatus):
        self.run.status = msg

    def on_cot_report(self, msg: CotReport):
        self.run.report = msg

    def on_gait_event(self, msg: GaitEvent):
        if msg.event == GaitEvent.EVENT_HEELSTRIKE:
            self.run.heelstrikes = max(self.run.heelstrikes, msg.step_index + 1)
            self.run.step_periods[msg.step_index] = msg.step_period

    def spin_once(self, timeout: float):
        self.spinner.spin_once(timeout_sec=timeout)

    def spin_until(self, condition, timeout: float):
        """Spin until ``condition()`` holds or ``timeout`` s (wall) have passed."""
        end = time.monotonic() + timeout
        while not condition() and time.monotonic() < end:
            self.spin_once(0.05)

    def close(self):
        context = self.context
        self.spinner.shutdown()
        self.destroy_node()
        rclpy.try_shutdown(context=context)
