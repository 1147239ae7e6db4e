# What sensor_msgs cannot hold exactly: the float stamp, the exact 4x4 pose, the ground truth.
std_msgs/Header header
float64 stamp
bool has_pose
float64[16] t_world_camera
bool has_gt_body
sensor_msgs/Image gt_body
bool has_gt_part
sensor_msgs/Image gt_part
string extra_json
