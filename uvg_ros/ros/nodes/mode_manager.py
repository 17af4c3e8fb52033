"""mode_manager: the controller node that walks at the operator's commanded speeds.

A ``ControllerNode`` (stamp echo, re-sends, failures: ``nodes.controller_node``) that
composes the library's controllers the way ros2_control's controller manager hosts
its controllers: one node owns ``/effort_command``, the active controller computes each
reply, and a switch (``control.modes.ModeMachine``) deactivates one and activates the
next within the same control period, on the state where it takes effect. The
alternative, a manager that reconfigures the separate ``uvg_controller`` over a
parameter service, would change a* some periods after the heelstrike (the service is
asynchronous to the loop) and would need two publishers of ``/effort_command`` for a
controller switch; here a switch is one assignment between two replies.

* ``/walk_command`` (``WalkCommand``, latched): a speed (m/s) or stop. A speed outside
  the design's stable band (``gait.speed_table``, made from the design and kept in its
  cache) is refused at once with the reason; any other waits for the next heelstrike
  (``ModeMachine.command``), the latest replacing an earlier one.
* Each state goes to ``graph.mode_driver.ModeDriver``, which decides (heelstrikes,
  speed changes, from rest: initiation, stopping, at rest) and names the controller
  that answers it; the node publishes its decisions.
* ``/mode_change`` (``ModeChange``, latched): one message as the run starts (the mode
  it starts in; ``previous_mode`` empty) and one per decision: switch, speed change or
  refusal.

Started on UVG's cycle (``initiation_plan`` empty) a stop is refused with its reason:
without the stopping plan the biped keeps walking. From rest (``initiation_plan`` and
``stopping_plan``: ``optim.transient`` files) it stands, starts, walks and stops as
``gait.from_rest.rest_walk`` does.
"""

from __future__ import annotations

import math

from uvg_ros_msgs.msg import ModeChange, WalkCommand

from uvg_ros.control.modes import WalkRequest
from uvg_ros.control.uvg import uvg_settings_from
from uvg_ros.gait.speed_table import speed_table
from uvg_ros.model.equations import BipedModel
from uvg_ros.ros import topics
from uvg_ros.ros.graph.mode_driver import ModeDriver
from uvg_ros.ros.graph.sim_start import check_a_star
from uvg_ros.ros.node_params import MODE_MANAGER
from uvg_ros.ros.nodes import parameters, process
from uvg_ros.ros.nodes.common import from_time, publisher, qos, set_time
from uvg_ros.ros.nodes.controller_node import ControllerNode
from uvg_ros.sim.controller import State


class ModeManagerNode(ControllerNode):
    NAME, LABEL, PARAMS = "mode_manager", "modes", MODE_MANAGER

    def build(self, values):
        check_a_star(values["a_star_deg"], f"{self.NAME}: ")
        model = BipedModel(self.load_biped(values))
        settings = uvg_settings_from(values)
        table = speed_table(model, settings)
        a_star = math.radians(values["a_star_deg"])
        self.driver = ModeDriver(
            model, table, settings, start_a_star=a_star,
            start_speed=values["start_speed"] or table.speed_for(a_star),
            ramp_deg=values["ramp_deg_per_step"],
            settle_tolerance=values["settle_tolerance"], plans=self.rest_plans(values, model),
            torque_limit=values["torque_limit"])
        self.pub_mode = publisher(self, ModeChange, topics.MODE_CHANGE)
        self.create_subscription(WalkCommand, topics.WALK_COMMAND.name, self.on_walk_command,
                                 qos(topics.WALK_COMMAND))
        self.get_logger().info(f"{self.driver.machine.mode} for {model.params.name}; speed "
                               f"band {table.describe_band()}")
        self.publish_decisions()
        return model, self.driver.active  # ``torques`` below asks the driver per state

    def rest_plans(self, values: dict, model: BipedModel):
        """The initiation and stopping plans of a run from rest (None: on the cycle)."""
        if not values["initiation_plan"]:
            return None
        from uvg_ros.gait.rest import RestPlans
        from uvg_ros.optim import transient

        files = [parameters.data_file(self.NAME, values[name], name)
                 for name in ("initiation_plan", "stopping_plan")]
        return RestPlans(*(transient.load(f, model) for f in files))

    def on_walk_command(self, msg: WalkCommand):
        time_s = from_time(msg.header.stamp) * 1e-9
        speed = None if msg.stop else float(msg.speed)
        if speed is not None and not (math.isfinite(speed) and speed > 0):
            self.get_logger().warning(f"refused a speed of {speed!r} m/s: not a positive "
                                      "number")
            return
        self.driver.command(WalkRequest(time_s, speed))
        self.publish_decisions()

    def torques(self, state: State):
        tau = self.driver.torques(state)
        self.publish_decisions()
        return tau

    def publish_decisions(self):
        for d in self.driver.take():
            msg = ModeChange(previous_mode=d.previous, mode=d.mode,
                             deactivate=list(d.deactivate), activate=list(d.activate),
                             target_speed=d.target_speed, a_star=d.a_star,
                             step_index=d.step, refused=d.refused, reason=d.reason)
            set_time(msg.header.stamp, round(d.time_s * 1e9))
            self.pub_mode.publish(msg)
            line = f"{d.time_s:.3f} s, step {d.step}: {d.previous or 'start'} -> {d.mode}: "
            if d.refused:  # (rclpy fixes a call site's severity: one call per level)
                self.get_logger().warning(line + f"refused: {d.reason}")
            else:
                self.get_logger().info(line + d.reason)

    def diagnostics(self, error, solve_time):
        return {"solve_time": float(solve_time), "success": error is None,
                "solver_status": self.driver.machine.mode if error is None else str(error)}

    def summary(self) -> str:
        return f"{self.driver.steps_done} steps, ending {self.driver.machine.mode}"


def main(args=None) -> int:
    return process.run(ModeManagerNode, ModeManagerNode.NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
