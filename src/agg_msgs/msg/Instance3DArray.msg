# All instances segmented in one point cloud.
std_msgs/Header header               # stamp and frame of the source cloud
uint32 source_point_count            # number of points in the source cloud
agg_msgs/Instance3D[] instances
