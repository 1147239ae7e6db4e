# A planner action: grasp hypothesis target and put it at destination, or stop.
string kind
int32 target
string destination
string label
