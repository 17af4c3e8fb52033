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
uint32 rejected_commands   # effort commands dropped: wrong names or length, a stamp of no current state, non-finite values
uint32 missed_deadlines    # realtime: states whose command had not arrived at the next tick
string detail              # free text for people (how the run ended); may be empty

# The run's counts so far (the final status: of the whole run).
bool run_started           # the first state has gone out (false while the simulator waits for its subscribers)
uint32 states_published    # /biped_state messages sent, re-sends not counted
uint32 resends             # /biped_state re-sent while the first command was awaited
uint32 commands_applied    # commands that set the held torques (one per control period)
uint32 clamped_commands    # commands cut to the torque limits
uint32 duplicate_commands  # second answers to a re-sent state (dropped)
uint32 foreign_rejected    # rejected commands from a publisher that is not a controller node
uint32 clocks_published    # /clock messages (lockstep only)
uint32 views_published     # states sent as /joint_states, /base_pose and /base_twist
uint32 batches_published   # /biped_state_batch messages
int32 realtime_priority    # SCHED_FIFO priority of the simulator's process (0: the normal scheduler)
float64 startup_s          # process start -> first state sent, s (NaN before the first state)

# Realtime mode (realtime true; zero or -1 in lockstep).
bool realtime              # the simulator runs in realtime mode
uint32 deadlines           # states that had a deadline (every state but the last)
uint32 overruns            # control periods with no tick of their own
# Of the final status only (late_replies -1 in a periodic one and in lockstep: these
# sort or scan every sample of the run). A percentile of no samples is -1.
int32 late_replies         # replies that came more than a control period after their state
int64 jitter_p50_us        # tick lateness (negative: early), median, us
int64 jitter_p99_us        # tick lateness, 99th percentile, us
int64 reply_p50_us         # reply latency (state sent -> its command received), median, us
int64 reply_p99_us         # reply latency, 99th percentile, us
