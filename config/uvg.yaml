# A run of the stack with the UVG controller: `uvg-ros run --params config/uvg.yaml`,
# or each node by hand: `ros2 run uvg_ros <node> --ros-args --params-file config/uvg.yaml`.
# ROS 2 parameter file: one section per node, `/**` for every node of the run. The
# nodes declare these parameters with types and ranges; a wrong type, a value out of
# range, an unknown key or an unknown controller stops the run with one line naming it.
# Doubles must be written as doubles (1.0, not 1). Units: SI, angles in degrees.

/**:
  ros__parameters:
    # Which controller node the run starts (<controller>_controller). config/nmpc.yaml
    # swaps it by this key and its own section.
    controller: uvg
    # The biped design (uvg_ros.model.params); relative paths: this file's directory, then
    # the working directory, then the uvg_ros share config/ directory.
    biped_file: biped.yaml
    # Virtual slope a* of the passive gait UVG replicates on level ground (deg,
    # downhill < 0); also picks the initial state (the passive gait at a*).
    a_star_deg: -0.6
    # Process layout: false = biped_sim and the controller in a process each, as
    # deployed; true = both nodes on one executor in one process (uvg-ros run --compose).
    compose: false
    # rclpy executor of every node: events (EventsExecutor) or single_threaded.
    executor: events

biped_sim:
  ros__parameters:
    mode: lockstep          # or realtime (uvg-ros run --mode realtime)
    realtime_priority: 50   # SCHED_FIFO priority in realtime mode (0: normal scheduler;
                            # a warning if the system refuses it)
    sched_slice_us: 100     # scheduler slice without SCHED_FIFO (lockstep): the loop's
                            # nodes take a core sooner from the bookkeeping (0: kernel's)
    control_period: 0.001   # s: 1 kHz zero-order hold
    slope_deg: 0.0          # level ground
    steps: 10               # heelstrikes, then the run is done (0: until a failure)
    max_time: 0.0           # s simulated; 0: no limit
    torque_limits: [50.0, 50.0, 50.0, 50.0]  # N m: leg1_hip, leg1_knee, leg2_hip, leg2_knee
    command_timeout: 2.0    # s wall without a valid command -> controller_timeout
    startup_timeout: 60.0   # s wall for discovery and the first command
    resend_period: 0.1      # s wall between re-sends of the first state
    # The messages besides the loop's own, at rates that serve their readers: each one
    # is a publish in the simulator and a wake-up of a reader on the two cores the loop
    # runs on (halving them raised the lockstep rate by about a tenth:
    # docs/perf/ros_graph_2026-12.md).
    marker_period: 0.04     # s simulated between stick-figure markers (25 Hz)
    clock_period: 0.02      # s simulated between /clock messages (lockstep; 50 Hz)
    views_period: 0.02      # s simulated between /joint_states, /base_pose, /base_twist
                            # (50 Hz; 0: every state; /biped_state comes with every state)
    state_batch: 20         # states per /biped_state_batch (the COT monitor's and the
                            # recorder's copy of every state, 50 Hz at 1 kHz; 1: a message
                            # per state)
    status_period: 0.5      # s wall between SimStatus messages

uvg_controller:
  ros__parameters:
    realtime_priority: 50   # SCHED_FIFO priority, as biped_sim's (uvg-ros run: 0 in lockstep)
    sched_slice_us: 100     # scheduler slice without SCHED_FIFO (lockstep): the loop's
                            # nodes take a core sooner from the bookkeeping (0: kernel's)
    diagnostics_every: 100  # ControllerDiagnostics every 100th update, 10 Hz at 1 kHz
                            # (closed form: the solve time is all they say; each one is a
                            # message on the loop's path)
    # Torso damping (UvgSettings.torso_damping, N m s/rad): each hip motor adds
    # torso_damping/2 * dth_c, so the torso receives -torso_damping * dth_c (eq. 13's
    # reaction). 0 = the paper's law. 1.0 takes the UVG closed loop's torso pair at
    # a* = -0.6 deg from 0.9933 to 0.8175 per step on config/biped.yaml (+1.1 % of
    # sin|a*| in COT) and from 0.9989 to 0.8202 on config/biped_v1.yaml
    # (`uvg-ros torso --params FILE --a-star -0.6 --json [--torso-damping 0]`).
    torso_damping: 1.0

cot_monitor:
  ros__parameters: {}

recorder:
  ros__parameters:
    bag_path: ""            # empty: the bag directory bags/<this file>-<time>-<pid> (uvg-ros run
                            # --bag PATH; a PATH ending in .mcap: one MCAP file)
    compression: zstd
    split_duration: 5.0     # s: a bag directory's split files span 5 s each; a killed
                            # recorder loses at most the open one (bag recover saves it)
