# uvg_ros biped CANDIDATE design (issue 12), found by `uvg-ros design` from config/biped.yaml
# scaled geometrically by 0.6699 (docs/design.md, "Design search"); config/biped.yaml is
# unchanged (the lead decides). A ~27 kg walker with 0.67 m legs under a 20 kg upper body
# and small rocker feet (arc radius 57 mm, centre 32 mm ahead of the tibia axis), like a
# small research biped; the torso hangs near vertical (-80 deg) under UVG.
# Command (2 local Dask workers, 28 min, 76 candidates):
#   nice -n 19 uvg-ros design --params biped_scaled.yaml --space config/design_space.yaml \
#       -o biped_candidate.yaml --workers 2 --time-limit 28
# Design search result (final) from /tmp/dsgn/biped_scaled.yaml (uvg-ros design).
# Searched: scale = 1.11767, foot.radius = 0.0568016, foot.offset = 0.0323294, femur.mass = 2.61448, femur.com = 0.184094, tibia.mass = 1.07796, torso.com = 0.0520257, torso.inertia = 0.868429
# Score -0.8691; at a* = -0.6 deg: speed 0.3170 m/s, period 0.7342 s, passive max|eig| 0.5285, closed-loop max|eig| 0.9797
# Stable range (search resolution): -2.000 .. -0.537 deg
# Re-verified from scratch (no seeds, scan ends to 0.01 deg): stable -2.000 .. -0.537 deg, speed 0.3170 m/s, period 0.7342 s, closed-loop max|eig| 0.9797, goals not all met
name: uvg_biped_candidate
gravity: 9.81
hip_mass: 0.0
femur: {mass: 2.6144800278813385, com: 0.18409449046625742, inertia: 0.0168177281156868, length: 0.3369267943943995}
tibia: {mass: 1.0779590760981692, com: 0.11979619356245315, inertia: 0.0056059093718956, length: 0.3369267943943995}
knee:
  type: fourbar
  range_deg: [-15.0, 120.0]
  femur_points:
  - [-0.011230893146479981, 0.011230893146479981]
  - [0.011230893146479981, 0.011230893146479981]
  tibia_points:
  - [0.011230893146479981, -0.011230893146479981]
  - [-0.011230893146479981, -0.011230893146479981]
kneecap: {stiffness: 3743.631048826661, damping: 6478.650535649648, engage_deg: 0.0, spring: 0.0}
foot:
  type: points
  points:
  - [-0.014199825, -0.312705284]
  - [-0.007835459, -0.320290038]
  - [-0.000250702, -0.326654399]
  - [0.008323875, -0.331604939]
  - [0.017627936, -0.334991354]
  - [0.027378757, -0.336710694]
  - [0.037279947, -0.336710694]
  - [0.047030769, -0.334991354]
  - [0.05633483, -0.331604939]
  - [0.064909407, -0.326654399]
  - [0.072494164, -0.320290038]
  - [0.07885853, -0.312705284]
  fit_order: 2
torso: {mass: 20.0, com: 0.052025695001625294, inertia: 0.8684285290236208, length: 0.44923572585919924}
