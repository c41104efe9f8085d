# An oriented 3D bounding box.
geometry_msgs/Pose center            # box centre (m) and orientation in the header's frame
geometry_msgs/Vector3 size_m         # full edge lengths along the box's local x, y, z axes (m)
