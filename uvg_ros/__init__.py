"""uvg_ros: Underactuated Virtual Gravity control of a planar kneed biped.

The numerical core (model, simulation, gaits, control laws, optimisation, metrics)
imports without rclpy; ``uvg_ros.nodes`` holds the thin ROS 2 wrappers.
"""

__version__ = "0.1.0"
