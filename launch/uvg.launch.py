"""The run of ``uvg-ros run`` for ``ros2 launch`` on a full ROS 2 install (optional).

    ros2 launch uvg_ros uvg.launch.py [params:=FILE] [steps:=N] [bag:=PATH]

The nodes, their parameters and environment are ``uvg_ros.ros.run_description.
describe_run``'s, the description ``uvg-ros run`` starts too; this file only turns
each described node into a ``launch_ros`` Node. The run ends when biped_sim does
(N steps, a failure, a controller timeout): launch then stops the other nodes with
SIGINT, and the recorder finalises its bag. Without the launcher's listener, there is
no summary: ``uvg-ros analyze BAG`` gives the run's figures.
"""

# ruff: noqa: I001 (this directory is named launch, so isort counts the launch package as ours)
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from uvg_ros.ros.run_description import ENDS_RUN, default_params_file, describe_run

ARGUMENTS = {
    "params": "ROS 2 parameter file of the run (default: uvg_ros's config/uvg.yaml)",
    "steps": "heelstrikes to simulate (default: the file's biped_sim.steps)",
    "bag": "MCAP file to write (default: bags/<params>-<time>.mcap)",
}


def nodes(context):
    given = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    run = describe_run(given["params"] or default_params_file(),
                       steps=int(given["steps"]) if given["steps"] else None,
                       bag=given["bag"] or None)
    return [_node(node) for node in run.nodes]


def _node(node):
    """A launch_ros Node of a described node; a process hosting several (the composed
    control loop) gets its parameters per node name, and no name remapping, which
    would rename every node in it."""
    own = dict(arguments=list(node.arguments), ros_arguments=node.ros_arguments()[1:]) \
        if node.hosted else dict(name=node.name,
                                 parameters=[str(node.params_file), node.overrides])
    return Node(package="uvg_ros", executable=node.executable, additional_env=node.env,
                output="screen", prefix=f"nice -n {node.nice}" if node.nice else None,
                **own,
                on_exit=Shutdown(reason=f"{ENDS_RUN} ended the run")
                if node.name == ENDS_RUN else None)


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value="", description=text)
         for name, text in ARGUMENTS.items()] + [OpaqueFunction(function=nodes)])
