# Completed shapes of all instances of one cloud.
std_msgs/Header header
agg_msgs/CompletedShape[] shapes
