# The classic compass-gait walker of the passive-walking literature (Goswami,
# Thuilot & Espiau 1996; Garcia et al. 1998): point masses, point feet, rigid legs.
# Hip mass 10 kg; each leg 5 kg at 0.5 m from the hip; legs 1 m; no inertia.
# Its period-one passive gait on a slope of about 3 deg validates the engine.
#
# Our model always has femur + tibia: the leg mass sits on the femur at its distal
# end (0.5 m from the hip), the tibia is massless, and the knee is held at zero by a
# constraint (knee.type rigid), which is what makes a massless link admissible.
name: compass_gait
gravity: 9.81
hip_mass: 10.0
femur: {mass: 5.0, com: 0.5, inertia: 0.0, length: 0.5}
tibia: {mass: 0.0, com: 0.0, inertia: 0.0, length: 0.5}
knee: {type: rigid}
foot: {type: point, position: [0.0, -0.5]}
# Literature convention: the rigid swing leg may pass through the ground at mid-swing.
scuff_check: false
