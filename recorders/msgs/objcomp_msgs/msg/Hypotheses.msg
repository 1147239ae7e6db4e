# Object hypotheses of a belief; composition c uses members[offsets[c]:offsets[c + 1]].
std_msgs/Header header
objcomp_msgs/Hypothesis[] hypotheses
uint32[] composition_offsets
int64[] composition_members
string composition_members_dtype
bool has_hidden_prob
bool has_hidden_p_red
float64 hidden_p_red
