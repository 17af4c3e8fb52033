"""Everything ROS 2: the topic map, node parameters, the ROS environment of the PyPI
wheels, rosbag2-style MCAP recordings and their analysis, the launcher, and the nodes.

Only ``nodes/`` and the launcher's graph listener import rclpy (and only when they
run); ``topics``, ``node_params``, ``rosenv``, ``bag`` and ``analyze`` work without a
ROS environment. May import the whole core.
"""
