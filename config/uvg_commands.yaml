# A run of the stack at commanded speeds: `uvg-ros run --params config/uvg_commands.yaml`
# (or `uvg-ros run --command "0.30@0 0.40@8"` with any UVG run file). The mode manager
# (controller: modes) walks under UVG at the a* of each commanded speed, from the design's
# speed table (made from the design, kept in its cache); it takes the uvg_controller
# section below too (the law's settings), its own section on top. The walk_commander
# plays the schedule on /walk_command at sim time. Same conventions as config/uvg.yaml.

/**:
  ros__parameters:
    controller: modes
    biped_file: biped.yaml
    a_star_deg: -0.6        # where the run starts when the first command is not at 0 s
    compose: false
    executor: events

biped_sim:
  ros__parameters:
    mode: lockstep          # the schedule plays on /clock, which lockstep publishes
    control_period: 0.001
    slope_deg: 0.0
    steps: 45               # heelstrikes: the change at 8 s and its settling fit
    torque_limits: [50.0, 50.0, 50.0, 50.0]
    command_timeout: 2.0
    startup_timeout: 60.0
    marker_period: 0.04
    clock_period: 0.02      # /clock every 20 ms of sim time: a command's latest moment
    views_period: 0.02
    state_batch: 20
    status_period: 0.5

uvg_controller:
  ros__parameters:
    torso_damping: 1.0      # as config/uvg.yaml (UvgSettings.torso_damping)

mode_manager:
  ros__parameters:
    diagnostics_every: 100
    ramp_deg_per_step: 0.25 # a* changes by at most this per step (gait.commands)
    settle_tolerance: 0.01  # a change phase ends within 1 % of the target speed

walk_commander:
  ros__parameters:
    # speeds in m/s at sim seconds, or stop@T (on UVG's cycle a stop is refused: it
    # needs the stopping plan of a run from rest, uvg-ros run --from-rest)
    command: "0.30@0 0.40@8"

cot_monitor:
  ros__parameters: {}

recorder:
  ros__parameters:
    bag_path: ""
    compression: zstd
    split_duration: 5.0
