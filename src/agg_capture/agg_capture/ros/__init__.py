"""ROS nodes of agg_capture (the only modules of this package that import rclpy)."""
