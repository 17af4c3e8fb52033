# Test fixture (not a walking design): a kneed biped exercising every model feature
# the physics tests need -- crossed four-bar knee, point-set foot, torso, kneecap.
name: kneed_test
gravity: 9.81
hip_mass: 8.0
femur: {mass: 3.0, com: 0.22, inertia: 0.06, length: 0.48}
tibia: {mass: 1.5, com: 0.2, inertia: 0.04, length: 0.47}
# Crossed ligaments: front femur point to back tibia point and vice versa
# (femur points relative to the femur's distal end, tibia points in the tibia frame).
knee:
  type: fourbar
  femur_points: [[0.02, 0.015], [-0.015, 0.01]]
  tibia_points: [[-0.018, -0.01], [0.02, -0.012]]
  range_deg: [-10.0, 100.0]
kneecap: {stiffness: 2000.0, damping: 10.0, engage_deg: 0.0}
# Nine points on an ellipse (semi-axes 0.12 m x 0.09 m, centred 0.02 m ahead of the
# shank axis): curvature varies along the sole, so the Fourier fit is exercised.
foot:
  type: points
  fit_order: 3
  points:
    - [-0.092763, -0.430782]
    - [-0.075202, -0.454789]
    - [-0.048829, -0.473724]
    - [-0.016085, -0.485835]
    - [0.020000, -0.490000]
    - [0.056085, -0.485835]
    - [0.088829, -0.473724]
    - [0.115202, -0.454789]
    - [0.132763, -0.430782]
torso: {mass: 6.0, com: 0.25, inertia: 0.3, length: 0.5}
