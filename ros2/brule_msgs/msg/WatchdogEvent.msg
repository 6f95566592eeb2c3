std_msgs/Header header
string source
string kind
float64 age_s
string detail
