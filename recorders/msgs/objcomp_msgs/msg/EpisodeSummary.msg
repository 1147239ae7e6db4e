# Written once after the last step: totals and the runner's summary dict (tagged JSON).
std_msgs/Header header
uint32 schema_version
uint32 n_steps
float64 total_reward
string summary_json
