"""control_loop: biped_sim and the controller node on one executor in one process.

ROS 2's composition pattern for the control loop: the simulator (``nodes.biped_sim``)
and the run's controller (``--controller uvg|nmpc``: ``nodes.uvg_controller`` or
``nodes.nmpc_controller``) are the same node classes as in their own processes, with
their own names, parameters and topics, added to one executor
(``process.run``); /biped_state and /effort_command then pass within one DDS
participant instead of between processes. The COT monitor and the recorder stay in
their own processes and see the same topics. The process ends when biped_sim ends the
run; its exit status is biped_sim's (or the controller's, if that one failed).

    python -m uvg_ros.ros.nodes.control_loop --controller uvg --ros-args --params-file F

``uvg-ros run --compose`` (or ``compose: true`` in the file's ``/**``) starts it in
place of the two processes; the separate layout stays the default, as deployed.
"""

from __future__ import annotations

import sys

from uvg_ros.ros.node_params import CONTROLLERS
from uvg_ros.ros.nodes import common, process
from uvg_ros.ros.nodes.biped_sim import BipedSim

NAME = "control_loop"


def controller_class(controller: str):
    """The node class of controller ``controller`` (a key of node_params.CONTROLLERS)."""
    if controller == "uvg":
        from uvg_ros.ros.nodes.uvg_controller import UvgControllerNode

        return UvgControllerNode
    if controller == "modes":
        from uvg_ros.ros.nodes.mode_manager import ModeManagerNode

        return ModeManagerNode
    from uvg_ros.ros.nodes.nmpc_controller import NmpcControllerNode

    return NmpcControllerNode


def main(args=None) -> int:
    argv = list(sys.argv if args is None else args)
    own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if len(own) != 2 or own[0] != "--controller" or own[1] not in CONTROLLERS:
        print(f"{NAME}: usage: control_loop --controller {{{','.join(CONTROLLERS)}}} "
              "--ros-args ...", file=sys.stderr)
        return common.EXIT_ERROR
    return process.run((BipedSim, controller_class(own[1])), NAME, argv)


if __name__ == "__main__":
    raise SystemExit(main())
