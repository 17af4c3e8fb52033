"""The graph's rules and data without ROS: the simulator's loop protocol, the start-up
state, the topic map and the fixed CDR layouts of the loop's messages. Nothing here
imports rclpy (``test_architecture`` checks)."""
