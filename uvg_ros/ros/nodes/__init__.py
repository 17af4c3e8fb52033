"""ROS 2 nodes: thin rclpy adapters from topics and parameters to the library core.

One node class per module, each with ``main(args=None)`` (the console script and the
``ros2 run uvg_ros <node>`` executable): ``biped_sim``, ``uvg_controller``,
``cot_monitor``, ``recorder``. ``common`` holds what they share (QoS from the topic
map, declared parameters, the start-up and shutdown sequence).
"""
