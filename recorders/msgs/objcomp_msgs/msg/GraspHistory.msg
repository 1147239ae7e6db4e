# The grasp history the step's belief was conditioned on (grasps before this step).
std_msgs/Header header
objcomp_msgs/GraspRecord[] records
