"""uvg_ros: Underactuated Virtual Gravity control of a planar kneed biped.

Subpackages, each importing only those above it in this list (``errors`` is shared)::

    model     parameters, foot, four-bar knee, equations of motion, generated C, names
      |
    sim       hybrid simulator (single-stance flow, named guards, impact) and its session
      |
    metrics   cost of transport (eq. 25), COT streams, walk reports
      |
    io        JSON-safe results, the TOPT trajectory file
      |
    control   the Controller protocol, UVG (eqs. 7-13) and NMPC (eq. 24)
      |
    gait      Poincare map, passive gaits, torso design, level-ground walks
      |
    optim     trajectory optimisation (TOPT, problem 16) by direct collocation
      |
    report    figures in the paper's style
    ------------------------------------------ the core above never imports ROS
    ros       topic map, node parameters, ROS environment, bags, launcher, nodes/
      |
    cli       ``uvg-ros``: one function per subcommand

``test/test_architecture.py`` checks these rules: the core imports without rclpy,
rosidl or uvg_ros_msgs, and no module imports a subpackage below its own.
"""

__version__ = "0.1.0"
