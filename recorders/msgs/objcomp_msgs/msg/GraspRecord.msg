# One executed grasp of the history; points are row-major k x 3 world coordinates.
int32 step
objcomp_msgs/Grasp grasp
bool success
float64[] target_points
float64 occlusion
bool has_moved_points
float64[] moved_points
string extra_json
