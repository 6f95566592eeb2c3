std_msgs/Header header
string planner
int64[] node_ids
# node positions in the map frame
geometry_msgs/Point[] waypoints
float64 expected_uncertainty
