"""ROS 2 nodes: thin rclpy adapters from topics and parameters to the library core.

One node class per module, each with ``main(args=None)`` (the console script and the
``ros2 run uvg_ros <node>`` executable): ``biped_sim``, ``uvg_controller``,
``nmpc_controller``, ``cot_monitor``, ``recorder``. ``controller_node`` is the base of
the controller nodes (any library ``Controller`` as a node), ``run_listener`` the node
``uvg-ros run`` watches a run with, ``common`` what all share (QoS from the topic map,
declared parameters, the start-up and shutdown sequence).
"""
