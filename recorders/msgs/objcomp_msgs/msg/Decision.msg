# A method's choice at one step.
std_msgs/Header header
string method
objcomp_msgs/Action action
float64 value
bool stop
bool has_grasp
objcomp_msgs/Grasp grasp
int64 seed
string[] timing_stages
float64[] timing_seconds
string info_json
string extra_json
