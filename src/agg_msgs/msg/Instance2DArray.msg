# All instances segmented in one image.
std_msgs/Header header               # stamp and frame of the source image
uint32 image_height                  # pixels
uint32 image_width                   # pixels
agg_msgs/Instance2D[] instances
