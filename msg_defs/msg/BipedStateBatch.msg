# The states of /biped_state in batches, for whoever keeps every state without being in
# the control loop: the recorder and the COT monitor (and tools). biped_sim sends every
# state once here (its first send; a re-sent state is not repeated), in order, every
# `state_batch` states and at the end of the run, after the last state's /biped_state.
# One message per batch instead of one per state to each bookkeeping reader: a DDS
# message costs the publisher and the reader per reader, and on the control loop's path
# /biped_state then goes to the controller alone.

std_msgs/Header header  # stamp: the last state's; frame_id: the fixed frame, "odom"
uint64 first_seq        # seq of the first state in `states`; they follow without gaps
BipedState[] states     # in stamp order, each as it was sent on /biped_state
