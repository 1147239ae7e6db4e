# Closes a step: every message of the step precedes it; a step without one is incomplete.
std_msgs/Header header
uint32 schema_version
int32 step
uint32 n_messages
bool has_outcome
float64 reward
float64 cumulative_reward
