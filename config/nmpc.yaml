# A run with the NMPC controller (paper §III, eq. 24) tracking the TOPT trajectory.
# Same structure as config/uvg.yaml: only `controller` and the controller's own
# section differ, so the rest of the stack runs unchanged. The nmpc_controller node
# is not written yet: until it is, `uvg-ros run --params config/nmpc.yaml` stops at
# once with "controller 'nmpc' is not available yet".

/**:
  ros__parameters:
    controller: nmpc
    biped_file: biped.yaml
    a_star_deg: -0.6

biped_sim:
  ros__parameters:
    mode: lockstep
    control_period: 0.001
    slope_deg: 0.0
    steps: 10
    torque_limits: [50.0, 50.0, 50.0, 50.0]
    command_timeout: 5.0    # s: NMPC solves take longer than a UVG update

# nmpc_controller:          # its parameters (horizons, Ts, weights, the TOPT
#   ros__parameters: {}     # reference file) are declared by that node

cot_monitor:
  ros__parameters: {}

recorder:
  ros__parameters:
    bag_path: ""
