"""live_view: the run, live, in Foxglove (``uvg-ros run --live [PORT]``).

Forwards ``/biped_markers``, ``/joint_states``, ``/base_pose``, ``/cot_report`` and
``/sim_status`` to a Foxglove WebSocket server on 127.0.0.1:``port``
(``uvg_ros.ros.live``), at most ``rate_hz`` times a second, newest message first.

It cannot slow the control loop: it is a process of its own; its subscriptions are
*best effort*, keep last 1 (10 for ``/cot_report``, which comes once a step), so no
publisher ever waits for it or resends to it; and they belong to a node no executor
waits on (``LiveView.taps``): the middleware keeps the newest sample and this process
wakes only on its own timer, ``rate_hz`` times a second, to take it (raw CDR, never
deserialised), not once per message. Between ticks, older samples are overwritten and
never reach Python.
"""

from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from uvg_ros.ros import compat, topics
from uvg_ros.ros.live import FORWARDED, LiveServer
from uvg_ros.ros.node_params import LIVE_VIEW as LIVE_VIEW_PARAMS
from uvg_ros.ros.nodes import common, process
from uvg_ros.ros.nodes.common import EXIT_OK
from uvg_ros.ros.nodes.parameters import declare
from uvg_ros.ros.nodes.recorder import message_class
from uvg_ros.ros.run_description import LIVE_VIEW

NAME = LIVE_VIEW
PARAMS = LIVE_VIEW_PARAMS
#: Samples kept per topic between ticks: the newest only, but every COT report.
DEPTH = {topics.COT_REPORT.name: 10}
#: Published once, at the start, latched: taken reliable and transient local (the map's
#: QoS) to get it whenever this node matches; no loop waits on a message sent once.
ONCE = {topics.ROBOT_DESCRIPTION.name}


class LiveView(Node):
    def __init__(self):
        super().__init__(NAME)
        v = declare(self, PARAMS)
        self.server = LiveServer(v["port"])
        # Not added to any executor: nothing wakes this process per message.
        self.taps = Node(f"{NAME}_taps", context=self.context)
        self.subscriptions_by_topic = {}
        for t in FORWARDED:
            profile = QoSProfile(history=HistoryPolicy.KEEP_LAST,
                                 depth=DEPTH.get(t.name, 1),
                                 reliability=ReliabilityPolicy.BEST_EFFORT,
                                 durability=DurabilityPolicy.VOLATILE)
            if t.name in ONCE:  # sent before this node may have matched
                profile = common.qos(t)
            self.subscriptions_by_topic[t.name] = self.taps.create_subscription(
                message_class(t.type), t.name, lambda _msg: None, profile, raw=True)
        self.forwarded = {t.name: 0 for t in FORWARDED}
        self.finished = False
        self.exit_code = EXIT_OK
        self.create_timer(1.0 / v["rate_hz"], self.on_tick)
        self.get_logger().info(f"live view on ws://127.0.0.1:{self.server.port}, "
                               f"{v['rate_hz']:g} Hz")

    def on_tick(self):
        for topic, sub in self.subscriptions_by_topic.items():
            for _ in range(DEPTH.get(topic, 1)):
                taken = compat.take_message(sub)
                if taken is None:
                    break
                data, info = taken
                received = info.get("received_timestamp") or time.time_ns()
                self.server.forward(topic, data, received)
                self.forwarded[topic] += 1

    def close(self, reason: str, spin=None):
        # What came since the last tick goes out first: the run's final /sim_status
        # comes right before the stop, and a run shorter than a status period (the
        # periodic ones are 0.5 s apart) otherwise showed a client none at all.
        self.on_tick()
        self.server.stop()
        self.taps.destroy_node()
        self.get_logger().info(f"live view stopped ({reason}); forwarded "
                               + ", ".join(f"{k} {n}" for k, n in self.forwarded.items()))


def main(args=None) -> int:
    return process.run(LiveView, NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
