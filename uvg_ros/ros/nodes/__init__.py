"""ROS 2 nodes: thin rclpy adapters from topics and parameters to the library core.

One node class per module, each with ``main(args=None)`` (the console script and the
``ros2 run uvg_ros <node>`` executable): ``biped_sim``, ``uvg_controller``,
``nmpc_controller``, ``cot_monitor``, ``recorder``, ``live_view``, and ``control_loop``
(biped_sim and the controller in one process). ``controller_node`` is the base of the
controller nodes (any library ``Controller`` as a node), ``run_listener`` the node
``uvg-ros run`` watches a run with. What they share, by role: ``process`` (``run``: a
node's start-up and shutdown), ``parameters`` (declared and checked), ``wire`` (the
loop's messages as CDR bytes), ``scheduling`` (SCHED_FIFO, scheduler slices),
``common`` (QoS, publishers, stamps, timers); ``sim_messages`` builds biped_sim's.
"""
