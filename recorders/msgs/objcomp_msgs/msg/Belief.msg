# Distinct compositions (canonical labellings, row-major n_compositions x n_patches) and weights.
std_msgs/Header header
uint32 n_compositions
uint32 n_patches
int32[] labels
float64[] weights
float64[] same_object
int64 seed
bool degenerate
float64 entropy
string stats_json
string extra_json
