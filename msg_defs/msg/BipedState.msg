# The full hybrid state of the biped at one control instant, published by the
# simulator (or robot) on /biped_state: the floating base, every joint and the stance
# leg in one message, so that a controller answers one message per control period
# (the lockstep round trip). Tools get the same state as standard messages:
# /joint_states (sensor_msgs/JointState: the motor joints and the torso),
# /base_pose (geometry_msgs/PoseStamped) and /base_twist (geometry_msgs/TwistStamped).

# Values of `stance_leg` (the same as GaitEvent's).
uint8 LEG_1=1
uint8 LEG_2=2

std_msgs/Header header  # stamp: sim time of the state, unique per state (a controller echoes it in EffortCommand.header.stamp); frame_id: the fixed frame, "odom"
uint64 seq              # 0-based index of this state in the run; a re-sent state repeats it
uint8 stance_leg        # leg in stance: LEG_1 or LEG_2
string[] name           # the generalised coordinates, in order: hip_x, hip_y, leg1_hip, leg1_knee, leg2_hip, leg2_knee[, torso] (uvg_ros.model.names.COORDINATES)
float64[] position      # q per name: the hip's position in the fixed frame (m; x along the ground in the walking direction, y along its normal), absolute femur angles, knee flexions and the torso angle (rad)
float64[] velocity      # dq per name, m/s and rad/s
# The motor torques actually held over the period that ended at this state (after
# torque limits): held from the state stamped `effort_stamp` (the one before) up to this
# one, zero-order hold. The COT monitor and the recorder take them from here, so a
# control period costs one message out. Empty on the run's first state (nothing held yet).
string[] effort_name    # the motor joints, in the order of uvg_ros.model.names.MOTOR_NAMES
float64[] effort        # N m per effort_name
builtin_interfaces/Time effort_stamp  # stamp of the state the torques were held from
