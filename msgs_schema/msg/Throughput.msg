# Pod retrievals completed in one window of simulated time, with the floor's
# state over that window. Published by fc_sim_node at the end of each window.
builtin_interfaces/Time window_start
builtin_interfaces/Time window_end
# Retrievals (pods presented at a station and picked) completed in the window.
uint32 completed
# completed scaled to one hour of sim time.
float64 rate_per_hour
# Per-station completions in the window, aligned with station_ids.
string[] station_ids
uint32[] station_completed
# Queue scale and integer queue limit per station in force at window end.
float64 rho
uint32 queue_limit
# Means over retrievals completed in the window (NaN when none completed).
float64 mean_retrieval_time_s
float64 digs_per_retrieval
float64 slides_per_retrieval
# Time-averaged over the window, in [0, 1].
float64 station_utilisation
float64 lane_occupancy
# Robot counts per state at window end, aligned with robot_state_names.
string[] robot_state_names
uint32[] robot_state_counts
# The run the window belongs to (fc-run's run id; empty for a simulator started
# without one). A tuner with a run id ignores windows of another.
string run_id
