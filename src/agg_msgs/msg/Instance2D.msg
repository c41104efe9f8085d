# One segmented particle in an image.
std_msgs/Header header               # stamp and frame of the source image

uint32 id                            # instance id, unique within one Instance2DArray
float32 score                        # confidence in [0, 1]
string label                         # class name, e.g. "rock", "calibration_ball"
sensor_msgs/RegionOfInterest bbox    # bounding box, pixels
agg_msgs/Mask mask                   # instance mask
bool touches_border                  # the mask touches the image border (truncated particle)
agg_msgs/Morphology2D morphology     # 2D size and shape of the mask
# Volume and weight from the seed's ellipsoid (ch. 5): L_max = 2c, L_min and a user-given 3D
# FER give the hidden dimension. NaN without a scale.
float64 ellipsoid_volume_m3
float64 estimated_mass_kg
bool fer_3d_rejected                 # the silhouette is flatter than the 3D FER: 2a = 2b = L_min
