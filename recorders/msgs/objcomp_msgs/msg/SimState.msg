# The physical state before the step, as raw little-endian array bytes, for branching.
std_msgs/Header header
bool has_state
string dtype
uint32[] shape
uint8[] data
