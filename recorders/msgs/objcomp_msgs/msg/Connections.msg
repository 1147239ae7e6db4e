# Candidate direct connections between patches and P(c_ij = 1); matrices are row-major.
std_msgs/Header header
uint32 n_patches
float64[] pair_prob
int64[] edges
int64[] occluded_edges
bool has_boundary_pixels
string boundary_pixels_dtype
int64[] boundary_pixels
bool has_occluding_pixels
string occluding_pixels_dtype
int64[] occluding_pixels
