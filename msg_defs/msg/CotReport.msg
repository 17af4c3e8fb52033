# Cost of transport (paper eq. 25), reported once per completed step.
# COT = energy / (M g distance): the mechanical energy of all motors (absolute
# power on the relative joint velocity, integrated over whole steps), divided by
# total mass times gravity times the horizontal hip distance travelled.

std_msgs/Header header     # stamp: sim time of the heelstrike that closed the step
uint32 step_index          # 0-based index of the step just completed
float64 step_cot           # COT of this step alone, dimensionless
float64 cumulative_cot     # COT over all steps so far, dimensionless
float64 step_energy        # motor energy spent in this step, J (>= 0)
float64 cumulative_energy  # motor energy spent over all steps so far, J (>= 0)
float64 step_distance      # horizontal hip displacement over this step, m
float64 cumulative_distance  # horizontal hip displacement over all steps so far, m
float64 speed              # mean walking speed of this step, m/s (step_distance / step period)
