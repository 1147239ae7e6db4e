# One surface patch; its points are the rows of Patches.points whose patch field equals index.
int32 index
int64 n_pixels
uint32 n_points
float64[3] centroid
float64[3] normal
float64[3] mean_rgb
float64 p_red
float64 area_m2
float64 occlusion
int32[4] bbox
int32 group
string extra_json
