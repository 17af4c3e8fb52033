"""The hybrid simulator: single-stance flow under held torques, named guards, impact.

``simulator`` (``Simulator``, ``SimConfig``, ``Trajectory``), ``compiled`` (its C
integrator: a phase of single stance per call, ``hybrid_dop853.c``), ``events`` (the named
guards of single stance, their signals and failure kinds), ``controller`` (``State`` and
the ``Controller`` protocol), ``session`` (control-period stepping, command checks and
torque limits: the simulator node's core without ROS). May import ``model``.
"""
