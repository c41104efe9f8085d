"""Pure core of agg_capture: particle library, stockpiles, sensors (no rclpy here)."""
