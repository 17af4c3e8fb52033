# What the operator asks of the biped: walk at a speed, or stop and stand.
# The mode manager (uvg_ros.control.modes) honours it at the next safe point (from
# standing at once, while walking at the next heelstrike) or refuses it with the reason
# in a ModeChange whose `refused` is true (a speed outside the design's stable band);
# the active controller keeps running either way.

std_msgs/Header header   # stamp: when the command was given (sim time in simulation)
bool stop                # true: come to rest in static double support (speed ignored)
float64 speed            # target mean walking speed, m/s (> 0; the design's stable band)
