# uvg_ros biped CANDIDATE design (issue 12); config/biped.yaml is unchanged (the lead decides).
# Found by `uvg-ros design` (differential evolution, 2 local Dask workers, 28 min, 76
# candidates) from config/biped.yaml scaled geometrically by 0.6699 (design_search.scaled):
#   nice -n 19 uvg-ros design --params biped_scaled.yaml --space config/design_space.yaml \
#       -o biped_candidate.yaml --workers 2 --time-limit 28
# This is the search's 2nd best (score -0.758); its best (score -0.869, upper range end
# -0.537 deg, 0.06 deg from a*) scuffs after 3 UVG steps at a* = -0.6 deg, this one walks.
# Searched values: scale = 0.928556, foot.radius = 0.0523719, foot.offset = 0.0270644, femur.mass = 2.61382, femur.com = 0.119505, tibia.mass = 0.850332, torso.com = 0.0368457, torso.inertia = 1.528
# A 27.4 kg walker, legs 0.56 m (femur and tibia 0.28 m, 2.6 + 0.85 kg), 20 kg upper body
# (COM 37 mm from the hip, 1.53 kg m^2), small rocker feet (arc radius 52 mm, centre 27 mm
# ahead of the tibia axis): the proportions of a child-sized research biped.
# Measured (commands in docs/design.md): passive stable range -3.381 .. -0.362 deg (lower end
# period doubling, upper end the gait vanishes: no_liftoff); at -0.6 deg speed 0.310 m/s,
# period 0.653 s, passive max|eig| 0.489, UVG closed-loop max|eig| 0.9933 (torso pair);
# UVG walk 30 steps: COT within +3.7 .. +5.2 % of sin|a*| from -0.45 to -2.5 deg.
name: uvg_biped_candidate
gravity: 9.81
hip_mass: 0.0
femur: {mass: 2.6138235061361277, com: 0.11950524739390882, inertia: 0.0116080118428796, length: 0.2799179878811601}
tibia: {mass: 0.8503321220810874, com: 0.09952639569107916, inertia: 0.0038693372809598665, length: 0.2799179878811601}
knee:
  type: fourbar
  range_deg: [-15.0, 120.0]
  femur_points:
  - [-0.00933059959603867, 0.00933059959603867]
  - [0.00933059959603867, 0.00933059959603867]
  tibia_points:
  - [0.00933059959603867, -0.00933059959603867]
  - [-0.00933059959603867, -0.00933059959603867]
kneecap: {stiffness: 3110.1998653462238, damping: 4905.998836163845, engage_deg: 0.0, spring: 0.0}
foot:
  type: points
  points:
  - [-0.015836134, -0.257585429]
  - [-0.009968104, -0.264578673]
  - [-0.002974858, -0.270446699]
  - [0.004931017, -0.275011162]
  - [0.013509484, -0.278133481]
  - [0.022499871, -0.279718736]
  - [0.0316289, -0.279718736]
  - [0.040619287, -0.278133481]
  - [0.049197754, -0.275011162]
  - [0.057103629, -0.270446699]
  - [0.064096875, -0.264578673]
  - [0.069964905, -0.257585429]
  fit_order: 2
torso: {mass: 20.0, com: 0.03684571270689744, inertia: 1.5279984838925122, length: 0.3732239838415468}
