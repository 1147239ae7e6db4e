# The result of executing a decision, with the task's reward.
std_msgs/Header header
bool success
int32[] lifted_bodies
string destination
float64 reward
bool stopped
float64 sim_time
string extra_json
