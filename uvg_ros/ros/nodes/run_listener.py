"""run_listener: the node of ``uvg-ros run`` itself (``uvg_ros.ros.launch.launcher``).

It listens, in the run's domain and in a context of its own (the launcher's process
keeps its signal handlers), to ``/sim_status`` (the final status), ``/cot_report``
(the last report) and ``/gait_events`` (heelstrike count and step periods), and hands
each message to the run it watches. It also reads the ROS graph: who publishes on the
run's topics (:meth:`RunListener.foreign_publishers`), and, before a run, which nodes
already live in a domain (:func:`domain_nodes`). Not a console script: the launcher
spins it.
"""

from __future__ import annotations

import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from uvg_ros_msgs.msg import CotReport, GaitEvent, SimStatus

from uvg_ros.ros import topics
from uvg_ros.ros.nodes.common import UNKNOWN_NODE_NAME, qos

NAME = "uvg_ros_run"
#: Node name of the probe of :func:`domain_nodes`.
PROBE = "uvg_ros_domain_probe"


def domain_nodes(domain: int, wait_s: float) -> list[str]:
    """Nodes other than the probe itself found in ``domain`` within ``wait_s`` s (wall):
    a short DDS discovery in a context of its own, returned as soon as one shows up."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = Node(PROBE, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        end = time.monotonic() + wait_s
        found: list[str] = []
        while not found and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
            found = [f"{ns.rstrip('/')}/{name}" for name, ns in
                     node.get_node_names_and_namespaces() if name != PROBE]
        executor.shutdown()
        node.destroy_node()
        return sorted(found)
    finally:
        rclpy.try_shutdown(context=context)


def foreign_lines(endpoints: dict, expected: dict[str, str], final: bool) -> list[str]:
    """``endpoints``: {topic: its publishers' endpoint infos (``node_name``,
    ``node_namespace``)}; ``expected``: {topic: the run's node publishing it}. One line
    per topic with publishers other than that one node; a second endpoint under its
    name counts as foreign too.

    An endpoint whose node is not named (yet, or any more: a stopping node's name can
    leave the graph before its endpoints) is left for a later call; the ``final`` call
    counts it, except one that may be the run's own node when that node's named
    endpoint is missing."""
    found = []
    for topic, own in expected.items():
        named, unnamed = [], []
        for i in endpoints[topic]:
            (unnamed if i.node_name == UNKNOWN_NODE_NAME else named).append(
                f"{i.node_namespace.rstrip('/')}/{i.node_name}")
        ours = [n for n in named if n == f"/{own}"]
        others = sorted(n for n in named if n != f"/{own}")
        if final:
            others += unnamed[0 if ours else 1:]
        if len(ours) > 1:
            others.append(f"a second /{own}")
        if others:
            found.append(f"foreign publisher on {topic}: {', '.join(others)} "
                         f"(only /{own} may publish it)")
    return found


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

    def foreign_publishers(self, expected: dict[str, str], final: bool = False) -> list[str]:
        """Publishers on the topics of ``expected`` ({topic: the run's node publishing
        it}) other than that one node, one line each (``foreign_lines``)."""
        return foreign_lines({topic: self.get_publishers_info_by_topic(topic)
                              for topic in expected}, expected, final)

    def node_names(self) -> set[str]:
        """The names of the nodes on the graph now (in the root namespace or not)."""
        return {name for name, _ns in self.get_node_names_and_namespaces()}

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
