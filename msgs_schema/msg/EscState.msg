# Published by esc_tuner_node after each update, once every parameter set has
# been answered. header.stamp is the sim time t_k of the update.
std_msgs/Header header
uint32 update_index
# False for a passive (fixed-policy) tuner: it measures but sets nothing.
bool active
# Mean throughput over the update interval (retrievals per hour), and the
# same divided by the nominal level.
float64 throughput
float64 throughput_normalised
EscParameter[] parameters
# The run the update belongs to (fc-run's run id; empty for a tuner started
# without one). A simulator with a run id ignores states of another.
string run_id
