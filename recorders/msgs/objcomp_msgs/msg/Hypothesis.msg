# One object hypothesis (a patch set) with its marginal probability and, when planned, its grasp.
int32[] patches
float64 probability
float64 hidden_prob
bool has_grasp
objcomp_msgs/Grasp grasp
