# All instances segmented in one image.
std_msgs/Header header               # stamp and frame of the source image
uint32 image_height                  # pixels
uint32 image_width                   # pixels
agg_msgs/Instance2D[] instances

# Scale of the morphology: metres per pixel and where it came from.
string SCALE_BALL = "ball"                   # the calibration ball found in this image
string SCALE_PARAMETER = "parameter"         # the node's scale_m_per_px parameter
string SCALE_CAMERA_DISTANCE = "camera_distance"   # CameraInfo focal length and distance_m
string SCALE_NONE = "none"                   # no scale: lengths are NaN, pixel values in *_px
float64 scale_m_per_px                       # 0 with SCALE_NONE
string scale_source
float64 ball_diameter_px                     # the ball's apparent diameter (0 if none found)
