# A run with the NMPC controller (paper §III.B, eq. 24) tracking the TOPT trajectory
# config/topt_v0.30.json (v = 0.3 m/s; `uvg-ros topt --params config/biped.yaml
# --speed 0.3 -o config/topt_v0.30.json` made it). Same structure as config/uvg.yaml:
# `controller` and the controller's own section differ, and the run starts on the
# trajectory's first state instead of the passive gait (test/test_nmpc.py checks that
# initial_q/initial_dq below equal the file's start state).
# `uvg-ros run --params config/nmpc.yaml` walks 10 steps and records a bag.

/**:
  ros__parameters:
    controller: nmpc
    biped_file: biped.yaml
    a_star_deg: -0.6        # unused by NMPC (biped_sim needs it only without initial_q)

biped_sim:
  ros__parameters:
    mode: lockstep          # or realtime (uvg-ros run --mode realtime)
    realtime_priority: 50   # SCHED_FIFO priority in realtime mode (0: normal scheduler;
                            # a warning if the system refuses it)
    sched_slice_us: 100     # scheduler slice without SCHED_FIFO (lockstep): the loop's
                            # nodes take a core sooner from the bookkeeping (0: kernel's)
    control_period: 0.001   # s: states at 1 kHz; the NMPC solves every Ts and holds
    clock_period: 0.02      # s simulated between /clock messages (lockstep; 50 Hz)
    slope_deg: 0.0
    steps: 10
    torque_limits: [50.0, 50.0, 50.0, 50.0]
    command_timeout: 5.0    # s wall
    # The trajectory's state at t = 0 (just after a heelstrike, leg 1 in stance).
    initial_q: [-0.15845244833835803, 0.5554932744565613, 0.0881216791685863, 0.00017453292519943296, -0.1945288641530799, 0.00017453292519931034, -1.4245358205714929]
    initial_dq: [0.424033130720787, 0.054640986180929635, -0.7633452108589767, -2.3290181845192715e-16, -0.5317551020818692, 0.482028097966756, -0.019144500193321142]
    initial_stance: 1

nmpc_controller:
  ros__parameters:
    realtime_priority: 50   # SCHED_FIFO priority, as biped_sim's (uvg-ros run: 0 in lockstep)
    sched_slice_us: 100     # scheduler slice without SCHED_FIFO (lockstep): the loop's
                            # nodes take a core sooner from the bookkeeping (0: kernel's)
    # Besides the two files and diagnostics_every, the fields of NmpcSettings
    # (uvg_ros.control.nmpc), at their defaults; `ros2 param describe` gives each.
    # Relative paths: this file's directory, the working directory, then share config/.
    trajectory_file: topt_v0.30.json
    horizon: 4              # p (52 ms at Ts)
    control_horizon: 3      # m
    sample_time: 0.013      # s, Ts (a multiple of the 1 ms control period)
    substeps: 5             # RK4 steps per Ts in f_d
    # Q (diagonal): q_angle / q_rate times q_state per state [th1f, th1k, th2f, th2k,
    # th_c, then rates] (stance leg = 1), times q_stage per prediction stage; R on the
    # deviation from the TOPT torque (docs/topt_nmpc.md has the tuning).
    q_angle: 1000.0
    q_rate: 0.3
    q_state: [0.2, 4.0, 1.0, 0.5, 1.0, 0.2, 4.0, 1.0, 0.5, 1.0]
    q_stage: [1.0, 1.0, 1.0, 3.0]
    r: 0.05                 # one set of weights for every reference in 0.2-0.45 m/s
    r_stage: [1.0, 1.0, 1.0, 1.0]
    q_height: 100000.0      # 1/m^2: swing-foot height error
    torque_limit: 50.0      # N m
    clearance_penalty: 10000.0
    # eq. 24's h2, h3 (knees) and bounds c on the predicted states, soft (exact L1,
    # bound_penalty); the slack taken is reported (max_constraint_slack)
    knee_min: -0.017453292519943295   # rad: -1 deg, the compliant cap's stance depth is ~0.1
    knee_max: 1.5
    femur_limit: 1.2
    torso_limit: 1.6
    rate_limit: 13.0        # rad/s: TOPT's 12 is active on the swing knee; 1 rad/s margin
    bound_penalty: 10000.0
    clearance_active: 0.005
    clearance_scale: 0.0    # x the plan's floor c sin(pi t/T); 0: the ground
    max_iterations: 4
    step_tolerance: 0.001
    qp_solver: daqp
    phase: time
    diagnostics_every: 1    # ControllerDiagnostics for every solve

cot_monitor:
  ros__parameters: {}

recorder:
  ros__parameters:
    bag_path: ""
    compression: zstd
