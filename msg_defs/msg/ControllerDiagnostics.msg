# One controller update: how long it took and whether it succeeded.
# Published by the UVG and NMPC controller nodes for every update.

std_msgs/Header header  # stamp: the stamp of the state the update answered
string controller       # which controller, e.g. "uvg" or "nmpc"
float64 solve_time      # wall-clock time of this update, s
string solver_status    # solver's own status text, e.g. IPOPT's "Solve_Succeeded"; "closed_form" for UVG
bool success            # true if the update produced a usable command from the solver
float64 cost            # objective value of the solve (NMPC); 0 where there is none
float64 tracking_error  # norm of the state error to the reference at this update (rad and m mixed, as the controller defines it)
uint32 fallback_count   # number of updates so far that used a fallback command instead of the solver's
uint32 update_count     # number of updates so far, this one included
