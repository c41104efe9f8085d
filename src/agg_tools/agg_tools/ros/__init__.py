"""The tools' ROS side: bag playback and recording on rclpy, message types (installed, or
generated from a bag's schemas), `ros2 topic echo`-style formatting, node introspection."""
