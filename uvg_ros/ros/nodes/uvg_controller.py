"""uvg_controller: the UVG law (``uvg_ros.control.uvg.UvgController``) as a ROS 2 node.

A ``ControllerNode`` (stamp echo, re-sends, failures; see
``uvg_ros.ros.nodes.controller_node``) around the library's UVG controller for the
design in ``biped_file``, the virtual slope ``a_star_deg`` and the ``UvgSettings``
fields (``torso_damping``). Every update (one per
distinct state) reports diagnostics: the solve time and ``closed_form``, or the reason
a state got no command.
"""

from __future__ import annotations

import math

from uvg_ros.control.uvg import UvgController, UvgLaw, uvg_settings_from
from uvg_ros.gait.passive import passive_model
from uvg_ros.model.equations import BipedModel
from uvg_ros.ros.graph.sim_start import check_a_star
from uvg_ros.ros.node_params import UVG_CONTROLLER
from uvg_ros.ros.nodes import process
from uvg_ros.ros.nodes.controller_node import ControllerNode


class UvgControllerNode(ControllerNode):
    NAME, LABEL, PARAMS = "uvg_controller", "uvg", UVG_CONTROLLER

    def build(self, values):
        check_a_star(values["a_star_deg"], f"{self.NAME}: ")
        model = BipedModel(self.load_biped(values))
        settings = uvg_settings_from(values)
        self.get_logger().info(f"UVG at a* = {values['a_star_deg']:g} deg for "
                               f"{model.params.name} (torso damping "
                               f"{settings.torso_damping:g} N m s/rad)")
        law = UvgLaw(passive_model(model.params), math.radians(values["a_star_deg"]),
                     settings)
        return model, UvgController(law)

    def diagnostics(self, error, solve_time):
        return {"solve_time": float(solve_time), "success": error is None,
                "solver_status": "closed_form" if error is None else str(error)}


def main(args=None) -> int:
    return process.run(UvgControllerNode, UvgControllerNode.NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
