# Joint efforts from a controller, answering one uvg_ros_msgs/BipedState of the
# simulator (or robot). header.stamp ties the answer to the state it was computed from
# (a state's stamp is unique in a run), so the receiver can reject stale or mismatched
# commands and count missed deadlines.

std_msgs/Header header  # stamp: the stamp of the BipedState this command answers (not the send time)
uint64 state_seq        # how many distinct states this controller answered before this one (0-based; a re-sent state's answer repeats it)
string[] name           # actuated joint names (uvg_ros.model.names.MOTOR_NAMES)
float64[] effort        # motor torque per joint in `name`, N m (same length as `name`)
string controller       # which controller produced it, e.g. "uvg" or "nmpc"
