# The foot contact switches of the biped: one entry per foot, closed (true) while the
# foot presses on the ground. Published with the joint encoders and the torso IMU of
# the same instant (one stamp), for the state estimator.

std_msgs/Header header   # stamp: when the switches were read; frame_id: empty
string[] name            # the feet's frames (uvg_ros.model.frames.foot_frame: foot_1, foot_2)
bool[] contact           # per foot in `name`: switch closed
