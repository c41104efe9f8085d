"""The ROS-facing part of agg_core: message conversions, QoS, node helpers, bag play/record.

This is the only subpackage of agg_core that imports rclpy or message types.
"""
