# One segmented particle in a point cloud.
std_msgs/Header header               # stamp and frame of the source cloud

uint32 id                            # instance id, unique within one Instance3DArray; the
                                     # CompletedShape made from this instance carries the same id
float32 score                        # confidence in [0, 1]
string label                         # class name, e.g. "rock"
uint32[] point_indices               # indices into the source cloud (row-major point order)
sensor_msgs/PointCloud2 points       # the instance's points (x, y, z float32 in m, more fields allowed)
agg_msgs/OrientedBox bbox            # oriented bounding box of the points
