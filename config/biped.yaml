# uvg_ros biped: a planar kneed walker with a torso, found by `uvg-ros design`
# (differential evolution, 2 local Dask workers, 28 min, 76 candidates; the search's 2nd
# best: its best, with a* 0.06 deg from the range's upper end, scuffed after 3 UVG steps)
# from the first design (config/biped_v1.yaml, kept for comparison) scaled by 0.6699:
#   nice -n 19 uvg-ros design --params biped_scaled.yaml --space config/design_space.yaml \
#       -o biped_candidate.yaml --workers 2 --time-limit 28
# Searched values: scale = 0.928556, foot.radius = 0.0523719, foot.offset = 0.0270644, femur.mass = 2.61382, femur.com = 0.119505, tibia.mass = 0.850332, torso.com = 0.0368457, torso.inertia = 1.528
# What it resembles: a 27.4 kg walker with 0.56 m legs (femur and tibia 0.28 m, 2.6 + 0.85
# kg), a 20 kg upper body (COM 37 mm above the hip, 1.53 kg m^2) and small rocker feet (arc
# radius 52 mm, centre 27 mm ahead of the tibia axis): the proportions of a child-sized
# research biped (legs of a 6-8 year old's length; a heavy trunk over light legs, the
# regime in which passive walkers are stable on shallow slopes, Garcia et al.'s simplest
# walker), which is what makes it walk at the paper's speed and cadence: the step period of a pendulum leg scales with
# sqrt(leg length), so 0.56 m legs give the paper's 0.65 s steps where v1's 0.90 m gave 0.82 s.
# SI units; angle conventions in uvg_ros/params.py. Measured (UVG_ROS_CACHE fresh):
#   uvg-ros passive --params config/biped.yaml --scan --from -1.5 --to -0.1 --step 0.05
#     stable -1.500 (window end) .. -0.362 deg (upper end: the gait vanishes, no_liftoff)
#   uvg-ros passive --params config/biped.yaml --scan --from -4 --to -0.1 --step 0.05
#     stable -3.381 (period doubling, |eig| 1.002 at -3.388) .. -0.362 deg
#   uvg-ros passive --params config/biped.yaml --slope -0.6
#     0.3104 m/s, period 0.6530 s, max|eig| 0.489
#   uvg-ros torso --params config/biped.yaml --a-star -0.6 --json  (config/uvg.yaml's
#   torso_damping 1.0): closed loop |eig| 0.8175 (torso pair), 0.486, 0.393, 0.066, ...;
#   with --torso-damping 0 (the paper's law) the torso pair is 0.9933
#   uvg-ros walk --params config/biped.yaml --a-star A --steps 30 --json: COT / sin|a*|
#     -1 = +6.6 % (-0.4), +5.7 (-0.6), +4.7 (-1.0), +4.2 (-1.5), +4.0 (-2.0), +3.9 (-2.5),
#     +3.3 % (-3.0 deg)
name: uvg_biped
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
