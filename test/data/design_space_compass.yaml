# A tiny design search for the tests: the compass gait's hip and leg masses, its stable
# range on -2 .. -6 deg (the upper end is the window's, the lower one the period
# doubling near -4.4 deg), no goals but the range's width.
parameters:
  hip_mass: [6.0, 14.0]
  femur.mass: [3.0, 7.0]
goals:
  a_star_deg: -3.0
  speed_mps: null
  step_period_s: null
  closed_loop_eig_max: null
  torque_max_nm: null
  range_min_deg: 0.6
evaluation:
  scan_from_deg: -2.0
  scan_to_deg: -6.0
  scan_step_deg: 0.5
  resolution_deg: 0.05
  closed_loop: false
search:
  popsize: 2
  maxiter: 0
  seed: 3
