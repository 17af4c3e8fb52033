"""uvg_ros: Underactuated Virtual Gravity control of a planar kneed biped.

Subpackages, each importing only itself and those above it in this list (plus the
shared ``errors``, ``settings``, ``progress`` and ``parallel``)::

    model     parameters, foot, four-bar knee, equations of motion, generated C, names
      |
    sim       hybrid simulator: single-stance flow, named guards, impact; the Controller
      |       protocol; control-period stepping (the simulator node's core)
    metrics   cost of transport (eq. 25), COT streams, walk reports
      |
    io        JSON-safe results
      |
    optim     trajectory optimisation (TOPT, problem 16): collocation, constraints,
      |       IPOPT passes, verification, the trajectory file
    control   UVG (eqs. 7-13) and NMPC (eq. 24), both Controllers
      |
    gait      Poincare map, passive gaits, torso design, level-ground walks
      |
    design    design search: the space file, candidates, their evaluation and score,
      |       the search driver (differential evolution, on Dask) and its resume
    benchmark Algorithm 1: UVG and TOPT+NMPC across speeds (points, sweep on Dask)
      |
    report    figures in the paper's style, the benchmark's figures and RESULTS.md
    ------------------------------------------ the core above never imports ROS
    ros       topic map, node parameters, ROS environment, bags, launcher, nodes/
      |
    cli       ``uvg-ros``: one module per group of subcommands

``test/test_architecture.py`` checks both rules: the core imports without rclpy, rosidl
or uvg_ros_msgs, and no module (function-local imports included) imports a subpackage
below its own.
"""

__version__ = "0.1.0"
