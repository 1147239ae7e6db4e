# One executed grasp of the history; points are float64 x, y, z world coordinates.
int32 step
objcomp_msgs/Grasp grasp
bool success
sensor_msgs/PointCloud2 target_points
float64 occlusion
bool has_moved_points
sensor_msgs/PointCloud2 moved_points
string extra_json
