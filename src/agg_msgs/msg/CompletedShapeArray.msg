# Completed shapes of all instances of one cloud.
std_msgs/Header header
agg_msgs/CompletedShape[] shapes
uint32 instance_count                # instances received
uint32 completed_count               # instances completed and measured
uint32 accepted_count                # completed instances that passed the shape-percentage filter
float32 shape_percentage_threshold   # the filter's threshold (seed: 0.75)
