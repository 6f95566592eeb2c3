# One AprilTag detection as range/bearing in the flattened base_link frame.
std_msgs/Header header
uint32 camera_index
uint32 tag_id
float64 range_m
float64 bearing_rad
# row-major covariance of (range_m, bearing_rad)
float64[4] covariance
# true when the online estimator ignored it (landmark treated as absent)
bool masked
