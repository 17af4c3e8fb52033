# uvg-ros run --params config/uvg_hardware.yaml: UVG as on a robot. biped_sim publishes
# what the robot's sensors give (joint encoders, a torso IMU, foot contact switches; the
# sensor_* parameters below, the hardware profile of docs/robot.md), the state_estimator
# makes /biped_state of them, and the UVG controller, unchanged, answers its estimate.
# The COT monitor and the recorder keep the simulator's true states
# (/biped_state_batch), so a bag compares the estimate's walk with the truth.
/**:
  ros__parameters:
    controller: uvg
    biped_file: biped.yaml
    a_star_deg: -0.6
    compose: false          # the estimator runs between biped_sim and the controller
    executor: events
    # the sensors, read by biped_sim and weighed by the state_estimator
    sensor_encoder_counts: 16384      # per revolution (14 bit)
    sensor_joint_angle_noise: 0.0001  # rad
    sensor_joint_rate_noise: 0.05     # rad/s: the drive's rate estimate
    sensor_imu_angle_noise: 0.002     # rad: the IMU's own pitch estimate
    sensor_gyro_noise: 0.02           # rad/s
    sensor_gyro_bias: 0.01            # rad/s: learnt by the estimator
    sensor_delay_periods: 0           # control periods
    sensor_seed: 0
biped_sim:
  ros__parameters:
    profile: hardware
    mode: lockstep
    control_period: 0.001
    steps: 10
    torque_limits: [50.0, 50.0, 50.0, 50.0]
    clock_period: 0.02
    views_period: 0.02
    state_batch: 20
uvg_controller:
  ros__parameters:
    diagnostics_every: 100
    torso_damping: 1.0
state_estimator:
  ros__parameters:
    estimator_joint_accel: 200.0  # rad/s^2 per period: of the order of the gait's
    estimator_torso_accel: 50.0
    estimator_bias_walk: 0.001
    estimator_bias_std: 0.1
cot_monitor:
  ros__parameters: {}
recorder:
  ros__parameters:
    bag_path: ""
    compression: zstd
