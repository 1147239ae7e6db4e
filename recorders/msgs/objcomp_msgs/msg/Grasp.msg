# A top-down parallel-jaw grasp in world coordinates.
float64[3] position
float64 yaw
float64 opening
float64[6] contacts
int32[] hypothesis
float64 top_z
string extra_json
