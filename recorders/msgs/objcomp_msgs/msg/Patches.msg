# The oversegmentation of one frame: label image, per-patch table and every patch's world points.
std_msgs/Header header
sensor_msgs/Image labels
objcomp_msgs/Patch[] patches
sensor_msgs/PointCloud2 points
float64[16] t_world_camera
string timings_json
string extra_json
