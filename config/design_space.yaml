# Design space for `uvg-ros design` (uvg_ros/design/), toward the design goals: a stable
# passive range >= 0.6 deg wide containing -0.6 deg; at a* = -0.6 deg a speed within
# 10 % of 0.30 m/s and a step period within 15 % of 0.67 s (the paper's UVG gait); the
# UVG closed loop's |eigenvalues| <= 0.95; UVG torques within 5 N m.
# Start from config/biped_v1.yaml scaled geometrically by 0.6699 (docs/design.md says how):
#   nice -n 19 uvg-ros design --params SCALED_START.yaml --space config/design_space.yaml \
#       -o NEW.yaml --workers 2 --time-limit 30
parameters:
  # scale: the start design scaled geometrically (lengths x s, inertias x s^2; the
  # gait keeps its angles and stability, period and speed x sqrt(s)); the others are
  # set on the scaled design.
  scale: [0.85, 1.15]
  # the rocker foot: radius and centre ahead of the tibia axis (rebuilt as an arc)
  foot.radius: [0.05, 0.30]
  foot.offset: [0.0, 0.05]
  femur.mass: [1.0, 4.0]
  femur.com: [0.06, 0.20]
  tibia.mass: [0.3, 1.2]
  # the torso sets the UVG closed loop's torso pair (0.9989 for config/biped_v1.yaml)
  torso.com: [0.01, 0.06]
  torso.inertia: [0.3, 3.0]
goals:
  a_star_deg: -0.6
  speed_mps: 0.30
  speed_tolerance: 0.10
  step_period_s: 0.67
  period_tolerance: 0.15
  closed_loop_eig_max: 0.95
  torque_max_nm: 5.0
  range_min_deg: 0.6
  # Not in the reported run (added after it; recommended): keep a* 0.1 deg inside the
  # range. The run's best had a* 0.06 deg from the end where its gait vanishes and
  # scuffed after 3 UVG steps.
  # a_star_margin_deg: 0.1
evaluation:
  scan_from_deg: -0.1
  scan_to_deg: -2.0
  scan_step_deg: 0.1
  resolution_deg: 0.02
  closed_loop: true
  # Not in the reported run (recommended): a UVG walk that must complete.
  # walk_steps: 10
search:
  popsize: 3
  maxiter: 20
  seed: 1
