# One discrete event of the walking gait, published by the biped simulator
# (and by anything else that watches the hybrid dynamics).
#
# A "heelstrike" closes step `step_index`; every other event ends the run or
# reports a failure mode that the simulator detected (it never hides one).

# Names used in `event`.
# swing foot reached the ground ahead of the stance foot
string EVENT_HEELSTRIKE="heelstrike"
# hip or torso went below its limit: the biped fell
string EVENT_FALL="fall"
# swing foot touched the ground mid-swing
string EVENT_SCUFF="scuff"
# a stance knee folded past its limit
string EVENT_KNEE_BUCKLE="knee_buckle"
# trailing foot did not leave the ground after impact
string EVENT_NO_LIFTOFF="no_liftoff"
# the state became NaN or infinite
string EVENT_NONFINITE="nonfinite"
# no effort command arrived in time
string EVENT_TIMEOUT="timeout"
# the requested number of steps or sim time was reached
string EVENT_DONE="done"

# Values of `stance_leg`.
uint8 LEG_1=1
uint8 LEG_2=2

std_msgs/Header header      # stamp: sim time of the event; frame_id: world frame
uint32 step_index           # 0-based index of the step this event ends or interrupts
uint8 stance_leg            # leg in stance before the event: LEG_1 or LEG_2
string event                # one of the EVENT_* names above
float64 hip_x               # horizontal hip position at the event, m (world frame, +x = walking direction)
float64 step_length         # horizontal distance between the feet at heelstrike, m (0 if not a heelstrike)
float64 step_period         # duration of the step that ends here, s (sim time)
float64 impact_energy_loss  # kinetic energy lost in the plastic impact, J (>= 0; 0 if no impact)
string detail               # free text for people: which limit, which value; may be empty
