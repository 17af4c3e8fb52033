"""The hybrid simulator: single-stance flow under held torques, named guards, impact.

``simulator`` (``Simulator``, ``SimConfig``), ``trajectory`` (what a run records:
``Trajectory``, ``StepEvent``, ``Failure``), ``compiled`` (its C integrator: a phase of
single stance per call, ``hybrid_dop853.c``), ``reference`` (the SciPy path of a phase),
``events`` (the named guards of single stance, their signals and failure kinds),
``controller`` (``State`` and the ``Controller`` protocol), ``session`` (control-period
stepping, command checks and torque limits: the simulator node's core without ROS). May
import ``model``.
"""
