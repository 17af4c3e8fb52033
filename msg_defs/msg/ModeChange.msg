# One decision of the mode manager: a controller switch, a speed change while walking,
# or a command refused. Published latched (transient local) so a late subscriber and a
# bag both see every mode; recorded in the run's bag.
#
# A switch follows ros2_control's controller-switching convention: the controllers in
# `deactivate` stop and those in `activate` start in the same control period.

# Values of `mode` and `previous_mode`.
string MODE_STANDING="standing"
string MODE_INITIATION="initiation"
string MODE_WALKING="walking"
string MODE_STOPPING="stopping"

std_msgs/Header header    # stamp: sim time of the decision
string previous_mode      # the mode before (equal to `mode` for a speed change or a refusal)
string mode               # the mode from now on
string[] deactivate       # controllers stopped by this switch (empty if none)
string[] activate         # controllers started by this switch (empty if none)
float64 target_speed      # commanded speed from now on, m/s (0 while standing or stopping)
float64 a_star            # UVG's virtual slope for target_speed, rad (0 outside walking)
uint32 step_index         # steps completed when the decision took effect
bool refused              # true: the command was not honoured (see reason); nothing changed
string reason             # why, for people: "initiation complete", "outside the band ..."
