# Joint efforts from a controller, answering one sensor_msgs/JointState of the
# simulator (or robot). The pair (header.stamp, state_seq) ties the answer to the
# state it was computed from, so the receiver can reject stale or mismatched
# commands and count missed deadlines.

std_msgs/Header header  # stamp: the stamp of the JointState this command answers (not the send time)
uint64 state_seq        # sequence number of the answered state, as published by the simulator
string[] name           # actuated joint names, same names as in the JointState
float64[] effort        # motor torque per joint in `name`, N m (same length as `name`)
string controller       # which controller produced it, e.g. "uvg" or "nmpc"
