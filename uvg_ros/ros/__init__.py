"""Everything ROS 2, by role (test/test_architecture.py checks the order; each group may
import itself and those before it, and the whole core):

* ``graph/``: the simulator's loop protocol and its start-up state, without ROS;
* what describes a run: ``topics`` (the topic map), ``node_settings`` (each node's
  settings dataclass) and ``node_params`` (the parameter tables made from them),
  ``rosenv`` (the ROS environment of the PyPI wheels), ``run_description`` (the nodes a
  run starts), ``teardown``, ``fixed_layout`` (CDR layouts of the loop's messages) and
  ``compat`` (rclpy workarounds, with the release each targets);
* ``bag/``: rosbag2-style MCAP recordings, written, read and recovered, without ROS;
* ``analyze`` (a recording, offline) and ``live`` (the Foxglove live view's server);
* ``nodes/``: the rclpy nodes and what they share;
* ``launch/``: ``uvg-ros run``, which starts and watches them.

rclpy is imported by ``nodes/``, ``fixed_layout`` and ``compat`` (and by ``launch/``
only when a run starts, through ``nodes.run_listener``); ``graph/``, ``bag/``,
``topics``, ``node_settings``, ``node_params``, ``rosenv``, ``run_description``,
``analyze`` and ``live`` import without a ROS environment.
"""
