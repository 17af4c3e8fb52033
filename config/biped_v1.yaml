# uvg_ros biped, first design (v1, hand-tuned; config/biped.yaml before the design search), kept
# for comparison with the current config/biped.yaml (found by `uvg-ros design`). A planar
# kneed walker with a torso designed for this project (the paper's design parameters are
# in a citation we do not have). SI units; angle conventions in uvg_ros/params.py. The
# passive reference (torso mass carried at the hip) walks passively and stably from
# -0.750 to -0.319 deg; at -0.6 deg 0.508 m/s with 0.819 s steps, faster than the paper's
# UVG (0.30 m/s, 0.67 s); the UVG closed loop's torso pair is 0.9989 without torso
# damping (docs/design.md has the figures and the commands).
name: uvg_biped_v1
gravity: 9.81

# No separate hip mass: the torso (20 kg) is the upper body. A heavy upper body over
# light legs keeps the legs' inertial disturbances small, the regime in which passive
# walkers are stable on very shallow slopes (Garcia et al.'s simplest walker).
hip_mass: 0.0

# Light legs, masses at about 40 % of the link from the proximal end.
femur: {mass: 2.0, com: 0.18, inertia: 0.03, length: 0.45}
tibia: {mass: 0.5, com: 0.16, inertia: 0.01, length: 0.45}

# Crossed four-bar ("cruciate") knee: ligaments 42 mm long crossing on the leg axis at
# zero flexion; the instantaneous centre of rotation stays close to the axis near
# extension, so the forward foot offset below keeps the stance knee on its cap.
knee:
  type: fourbar
  femur_points: [[-0.015, 0.015], [0.015, 0.015]]   # femur frame, from its distal end
  tibia_points: [[0.015, -0.015], [-0.015, -0.015]]  # tibia frame, from its origin
  range_deg: [-15.0, 120.0]

# Stiff Hunt-Crossley kneecap: ~0.1 deg of hyperextension under stance load; the
# damping absorbs the knee strike (most of it merges with heelstrike in this gait).
kneecap: {stiffness: 5000.0, damping: 10000.0}

# Rocker foot: a 0.25 m radius arc centred 40 mm ahead of the tibia axis, given as
# points (tibia frame). The large radius cuts heelstrike losses (shallow slopes); the
# forward offset puts the ground reaction ahead of the knee so stance locks it.
foot:
  type: points
  fit_order: 2
  points:
    - [-0.164788, -0.343394]
    - [-0.136777, -0.376777]
    - [-0.103394, -0.404788]
    - [-0.065655, -0.426577]
    - [-0.024705, -0.441481]
    - [0.018211, -0.449049]
    - [0.061789, -0.449049]
    - [0.104705, -0.441481]
    - [0.145655, -0.426577]
    - [0.183394, -0.404788]
    - [0.216777, -0.376777]
    - [0.244788, -0.343394]

# Torso at the hip (UVG, eqs. 10-13): its gravity torque m g r cos(th_c) balances the
# femoral motors' reaction u_c at an angle in the 4th quadrant.
torso: {mass: 20.0, com: 0.025, inertia: 2.0, length: 0.60}
