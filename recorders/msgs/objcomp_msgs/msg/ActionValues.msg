# The value of every candidate action the method considered; chosen indexes the executed one.
std_msgs/Header header
string method
objcomp_msgs/Action[] candidates
float64[] values
int32 chosen
