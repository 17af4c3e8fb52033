"""nmpc_controller: NMPC tracking a TOPT trajectory (``uvg_ros.control.nmpc``) as a ROS 2 node.

A ``ControllerNode`` (stamp echo, re-sends, failures; see
``uvg_ros.ros.nodes.controller_node``) around ``NmpcController``. Loads the trajectory
file named by ``trajectory_file`` and refuses, at start-up with one line, a file solved
for other model parameters than ``biped_file``'s. A new NMPC solve every
``sample_time`` of sim time and right after each heelstrike, the held torques in
between (zero-order hold over Ts).

Each solve is an update and reports diagnostics (every ``diagnostics_every``-th is
published): ``solve_time`` (s, wall), ``solver_status`` (converged, max_iterations or
fallback:<why>), ``success`` (false for a fallback), ``cost`` (eq. 24 merit),
``tracking_error`` (max |angle error| to the reference at that state, rad),
``fallback_count`` and ``update_count`` (solves so far). A failed solve applies the
reference feedforward torque (the documented fallback of ``uvg_ros.control.nmpc``);
torques are always finite.
"""

from __future__ import annotations

import math
import time

from uvg_ros.control.nmpc import NmpcController, settings_from
from uvg_ros.model.equations import BipedModel
from uvg_ros.optim.trajectory_file import load as load_trajectory
from uvg_ros.ros.node_params import NMPC_CONTROLLER
from uvg_ros.ros.nodes import parameters, process
from uvg_ros.ros.nodes.controller_node import ControllerNode


class NmpcControllerNode(ControllerNode):
    NAME, LABEL, PARAMS = "nmpc_controller", "nmpc", NMPC_CONTROLLER

    def build(self, values):
        params = self.load_biped(values)
        trajectory_file = parameters.data_file(self.NAME, values["trajectory_file"],
                                           "trajectory_file")
        model = BipedModel(params)
        reference = load_trajectory(trajectory_file, params)
        settings = settings_from(values)
        start = time.perf_counter()
        controller = NmpcController(model, reference, settings)
        self.solves = 0
        self.get_logger().info(
            f"NMPC (p={settings.horizon}, m={settings.control_horizon}, "
            f"Ts={settings.sample_time:g} s) tracking {trajectory_file.name} "
            f"({reference.speed:.3f} m/s, T={reference.period:.3f} s) for {params.name}; "
            f"set up in {time.perf_counter() - start:.2f} s")
        return model, controller

    def diagnostics(self, error, solve_time):
        c = self.controller
        if error is not None or c.updates == self.solves:  # no new solve in this call
            return None
        self.solves, u = c.updates, c.last
        return {"solve_time": float(u.solve_time), "solver_status": u.status,
                "success": not u.fallback,
                "cost": float(u.cost) if math.isfinite(u.cost) else 0.0,
                "tracking_error": math.radians(u.angle_error_deg)
                if math.isfinite(u.angle_error_deg) else 0.0,
                "fallback_count": int(c.fallbacks), "update_count": int(c.updates)}

    def summary(self):
        s = self.controller.summary()
        return (f"{s['updates']} NMPC solves, {s['fallbacks']} fallbacks, solve time median "
                f"{1e3 * s['solve_time_median_s']:.2f} ms, p99 "
                f"{1e3 * s['solve_time_p99_s']:.2f} ms (Ts {1e3 * s['sample_time_s']:g} ms), "
                f"max tracking error {s['max_tracking_error_deg']:.3f} deg")


def main(args=None) -> int:
    return process.run(NmpcControllerNode, NmpcControllerNode.NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
