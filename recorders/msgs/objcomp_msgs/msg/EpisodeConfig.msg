# Everything that determines an episode; the first message of every recording.
# schema_version names the layout of every objcomp_msgs message in the file.
uint32 schema_version
string software_version
string task
string method
string suite
int64 scene_index
int64 seed
int64 max_steps
uint32 width
uint32 height
bool camera_noise
string mcmc_json
string planner_json
# EpisodeConfig fields this schema has no slot for (tagged JSON, see recorders/tagged_json.py)
string extra_json
