std_msgs/Header header
string state
# index into the plan's nodes of the current target, -1 when none
int32 target_index
uint32 plan_node_count
float64 distance_to_target_m
float64 heading_error_rad
string detail
