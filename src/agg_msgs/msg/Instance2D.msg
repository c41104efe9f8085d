# One segmented particle in an image.
std_msgs/Header header               # stamp and frame of the source image

uint32 id                            # instance id, unique within one Instance2DArray
float32 score                        # confidence in [0, 1]
string label                         # class name, e.g. "rock", "calibration_ball"
sensor_msgs/RegionOfInterest bbox    # bounding box, pixels
agg_msgs/Mask mask                   # instance mask
bool touches_border                  # the mask touches the image border (truncated particle)
agg_msgs/Morphology2D morphology     # 2D size and shape of the mask
