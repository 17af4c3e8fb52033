"""walk_commander: plays a command schedule on ``/walk_command`` at simulated time.

The schedule (parameter ``command``: ``"0.30@0 0.40@8 stop@16"``, speeds in m/s or
``stop`` at sim seconds; ``control.modes.parse_schedule``) is played against the sim
clock, ``/clock`` (biped_sim publishes it in lockstep): each command goes out, once, on
the first clock message at or after its time, stamped with that clock time (when the
command was given). ``/walk_command`` is latched, so a mode manager or recorder that
matches late still gets every command. The operator's own commands take the same topic
(``ros2 topic pub /walk_command uvg_ros_msgs/msg/WalkCommand``).
"""

from __future__ import annotations

from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from uvg_ros_msgs.msg import WalkCommand

from uvg_ros.control.modes import parse_schedule
from uvg_ros.errors import ParameterError, UvgError
from uvg_ros.ros import topics
from uvg_ros.ros.node_params import COMMANDER, WALK_COMMANDER
from uvg_ros.ros.nodes import process
from uvg_ros.ros.nodes.common import EXIT_OK, from_time, publisher, qos, set_time
from uvg_ros.ros.nodes.parameters import declare


class WalkCommander(Node):
    NAME = COMMANDER

    def __init__(self):
        super().__init__(self.NAME)
        values = declare(self, WALK_COMMANDER)
        try:
            self.schedule = parse_schedule(values["command"]) if values["command"].strip() \
                else []
        except UvgError as err:
            raise ParameterError(f"{self.NAME}: parameter 'command': {err}") from None
        self.finished = False
        self.exit_code = EXIT_OK
        self.sent = 0
        self.pub = publisher(self, WalkCommand, topics.WALK_COMMAND)
        self.create_subscription(Clock, topics.CLOCK.name, self.on_clock,
                                 qos(topics.CLOCK, depth=10))
        self.get_logger().info("schedule: " + (" ".join(str(r) for r in self.schedule)
                                               or "none"))

    def on_clock(self, msg: Clock):
        now_ns = from_time(msg.clock)
        while self.sent < len(self.schedule) and \
                round(self.schedule[self.sent].time_s * 1e9) <= now_ns:
            request = self.schedule[self.sent]
            command = WalkCommand(stop=request.is_stop,
                                  speed=0.0 if request.is_stop else float(request.speed))
            set_time(command.header.stamp, now_ns)
            self.pub.publish(command)
            self.sent += 1
            self.get_logger().info(f"{request} sent at {now_ns * 1e-9:.3f} s")

    def close(self, reason: str, spin=None):
        self.get_logger().info(f"stopping ({reason}): {self.sent} of {len(self.schedule)} "
                               "commands sent")


def main(args=None) -> int:
    return process.run(WalkCommander, WalkCommander.NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
