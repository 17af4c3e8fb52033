"""Everything ROS 2: the topic map, node parameters, the ROS environment of the PyPI
wheels, rosbag2-style MCAP recordings and their analysis, the launcher, and the nodes.

Only ``nodes/`` imports rclpy (the launcher only when a run starts, through
``nodes.run_listener``); ``topics``, ``node_params``, ``rosenv``, ``bag`` and
``analyze`` import without a ROS environment. May import the whole core.
"""
