"""cot_monitor: eq. 25 cost of transport online, per step and cumulative.

Feeds ``uvg_ros.metrics.cot_stream.CotStream`` (the library's ``CotAccumulator`` underneath)
with every state of ``/biped_state_batch`` (rates, hip position, stance leg, and the torques
the simulator held over the period that led to the state; the batches of ``/biped_state``
spare the control loop a reader) and ``/gait_events`` (heelstrikes), and publishes a
``/cot_report`` for every completed step (latched: the last report waits for late
subscribers). The offline analysis of a bag runs the same stream on the same messages,
so both give the same figures.

A malformed input (a state ``wire.StateReader`` refuses, held torques
``sim.session.check_command`` refuses) is ignored, counted (``rejected``) and logged: a
step whose torques never come stays open rather than report a NaN COT.
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.node import Node
from uvg_ros_msgs.msg import BipedState, BipedStateBatch, CotReport, GaitEvent, SimStatus

from uvg_ros.errors import UvgError
from uvg_ros.metrics.cot_stream import CotStream
from uvg_ros.model import params as biped_params
from uvg_ros.model.equations import BipedModel
from uvg_ros.ros import topics
from uvg_ros.ros.node_params import COT_MONITOR
from uvg_ros.ros.nodes import parameters, process
from uvg_ros.ros.nodes.common import EXIT_OK, from_time, qos, to_time
from uvg_ros.ros.nodes.parameters import declare
from uvg_ros.ros.nodes.wire import StateReader
from uvg_ros.sim.session import CommandRejected, check_command

#: The monitor must see every state and torque of a run; a deep reader queue rides out a
#: slow moment of this Python process instead of dropping samples (10000 batches: 1000 s
#: of a 1 kHz run in batches of 10).
MONITOR_DEPTH = 10000

NAME = "cot_monitor"


class CotMonitor(Node):
    def __init__(self):
        super().__init__(NAME)
        v = declare(self, COT_MONITOR)
        biped_file = parameters.data_file(NAME, v["biped_file"], "biped_file")
        self.model = BipedModel(biped_params.load(biped_file))
        self.stream = CotStream(self.model)
        self.read_state = StateReader(self.model)
        self.finished = False
        self.exit_code = EXIT_OK
        self.rejected = 0  # malformed inputs ignored
        self.pub = self.create_publisher(CotReport, topics.COT_REPORT.name,
                                         qos(topics.COT_REPORT))
        self.create_subscription(BipedStateBatch, topics.BIPED_STATE_BATCH.name,
                                 self.on_batch, qos(topics.BIPED_STATE_BATCH, MONITOR_DEPTH))
        self.create_subscription(GaitEvent, topics.GAIT_EVENTS.name, self.on_gait_event,
                                 qos(topics.GAIT_EVENTS, MONITOR_DEPTH))
        self.create_subscription(SimStatus, topics.SIM_STATUS.name, self.on_sim_status,
                                 qos(topics.SIM_STATUS))

    def on_batch(self, msg: BipedStateBatch):
        for state in msg.states:
            self.on_state(state)

    def on_state(self, msg: BipedState):
        try:
            state = self.read_state(msg)
        except UvgError as err:
            self.rejected += 1
            self.get_logger().error(f"ignoring a biped state: {err}", throttle_duration_sec=1.0)
            return
        if len(msg.effort_name) or len(msg.effort):  # held from the state before this one
            try:
                tau = check_command(msg.effort_name, msg.effort)
            except CommandRejected as err:  # the state itself is still good
                self.rejected += 1
                self.get_logger().error(f"ignoring the torques of a biped state: {err}",
                                        throttle_duration_sec=1.0)
            else:
                self.publish(self.stream.add_effort(from_time(msg.effort_stamp), tau))
        self.publish(self.stream.add_state(from_time(msg.header.stamp), state.dq, state.q[0],
                                           state.stance))

    def on_gait_event(self, msg: GaitEvent):
        if msg.event == GaitEvent.EVENT_HEELSTRIKE:
            self.publish(self.stream.add_heelstrike(from_time(msg.header.stamp),
                                                    msg.step_index, msg.hip_x,
                                                    msg.step_period))
        else:  # the run's end, stamped with its last state
            self.publish(self.stream.end(from_time(msg.header.stamp)))

    def on_sim_status(self, msg: SimStatus):
        if msg.status != SimStatus.STATUS_RUNNING:
            self.publish(self.stream.end(from_time(msg.header.stamp)))

    def publish(self, reports):
        for r in reports:
            msg = CotReport(step_index=r["step_index"], step_cot=float(r["step_cot"]),
                            cumulative_cot=float(r["cumulative_cot"]),
                            step_energy=float(r["step_energy"]),
                            cumulative_energy=float(r["cumulative_energy"]),
                            step_distance=float(r["step_distance"]),
                            cumulative_distance=float(r["cumulative_distance"]),
                            speed=float(r["speed"]))
            msg.header.stamp = to_time(r["stamp"])
            self.pub.publish(msg)
            self.get_logger().info(f"step {r['step_index']}: COT {r['step_cot']:.4f}, "
                                   f"cumulative {r['cumulative_cot']:.4f}, "
                                   f"speed {r['speed']:.3f} m/s")

    def close(self, reason: str, spin=None):
        # A run whose last inputs never came (a lost message): report what there is.
        self.publish(self.stream.flush())
        if self.rejected:
            self.get_logger().warning(f"stopping ({reason}): ignored {self.rejected} "
                                      "malformed messages")
        self.pub.wait_for_all_acked(Duration(seconds=1.0))


def main(args=None) -> int:
    return process.run(CotMonitor, NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
