"""What every node uses: QoS from the topic map, publishers, message stamps, the
steady-clock timer, taking queued messages ahead of the executor, the process's age.
"""

from __future__ import annotations

import os
from pathlib import Path

from builtin_interfaces.msg import Time
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from uvg_ros.ros import compat
from uvg_ros.ros.run_description import (
    NODE_EXIT_ERROR,
    NODE_EXIT_OK,
    NODE_EXIT_RUN_FAILED,
)
from uvg_ros.ros.topics import Topic

#: The node name the ROS graph gives an endpoint whose node's name it does not know (yet,
#: or any more).
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"
#: Exit statuses of the nodes (``run_description``: the launcher reads them too).
EXIT_OK, EXIT_ERROR, EXIT_RUN_FAILED = NODE_EXIT_OK, NODE_EXIT_ERROR, NODE_EXIT_RUN_FAILED


def qos(topic: Topic, depth: int | None = None) -> QoSProfile:
    """The topic map's QoS for ``topic``: reliable, keep last, volatile or latched."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth or topic.depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if topic.latched
                      else DurabilityPolicy.VOLATILE)


def publisher(node, msg_type, topic: Topic):
    """``node``'s publisher of ``msg_type`` on ``topic`` with the topic map's QoS."""
    return node.create_publisher(msg_type, topic.name, qos(topic))


def to_time(ns: int) -> Time:
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def set_time(stamp, ns: int):
    """Set the builtin_interfaces/Time ``stamp`` in place to ``ns`` nanoseconds."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def from_time(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def steady_timer(node, period: float, callback):
    """A timer of ``node`` on the steady clock (time.monotonic's), not the system clock a
    node's timers use by default: a clock step would shift every tick."""
    return node.create_timer(period, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


def take_queued(subscription, callback) -> int:
    """Take the messages waiting in ``subscription``'s reader and pass each to
    ``callback(msg, info)`` now, ahead of the executor; returns how many.

    For a tick that runs while the command it checks for is already here: executors
    dispatch a due timer before a waiting message, so the tick would see no command
    and count a miss for a reply that did arrive in time. The executor later finds the
    reader empty and skips it."""
    taken = 0
    while True:
        pair = compat.take_message(subscription)
        if pair is None:
            return taken
        callback(*pair)
        taken += 1


def process_age() -> float:
    """Seconds since this process started (Linux: /proc), nan where unknown."""
    try:
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return uptime - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return float("nan")
