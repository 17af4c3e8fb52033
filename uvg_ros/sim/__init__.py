"""The hybrid simulator: single-stance flow under held torques, named guards, impact.

``simulator`` (``Simulator``, ``State``, ``SimConfig``, ``Trajectory``), ``session``
(control-period stepping, command checks and torque limits: the simulator node's core
without ROS). May import ``model``.
"""
