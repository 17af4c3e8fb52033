# State of a simulation run, published by the biped simulator periodically and
# once more, latched, when the run ends.

# Values of `status`.
string STATUS_RUNNING="running"
# requested steps or sim time reached
string STATUS_DONE="done"
string STATUS_FALL="fall"
string STATUS_SCUFF="scuff"
string STATUS_KNEE_BUCKLE="knee_buckle"
string STATUS_NO_LIFTOFF="no_liftoff"
string STATUS_NONFINITE="nonfinite"
# no valid effort command arrived in time
string STATUS_CONTROLLER_TIMEOUT="controller_timeout"

std_msgs/Header header     # stamp: current sim time
string status              # one of the STATUS_* names above (others may be added)
uint32 steps_completed     # heelstrikes so far
float64 sim_time           # simulated time since the start of the run, s
uint32 rejected_commands   # effort commands dropped: wrong names or length, stale or unknown state_seq, non-finite values
uint32 missed_deadlines    # states for which no valid command arrived before the simulator moved on
string detail              # free text for people; may be empty
