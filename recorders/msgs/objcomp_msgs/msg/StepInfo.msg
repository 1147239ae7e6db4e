# Per-stage seeds and wall-clock timings of one step, in the order the stages ran.
std_msgs/Header header
int32 step
string[] seed_stages
int64[] seed_values
string[] timing_stages
float64[] timing_seconds
string extra_json
