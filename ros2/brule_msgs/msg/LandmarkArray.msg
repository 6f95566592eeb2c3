std_msgs/Header header
uint32[] tag_ids
float64[] x_m
float64[] y_m
# per landmark: xx, xy, yy of its position covariance (3 entries each)
float64[] covariance
