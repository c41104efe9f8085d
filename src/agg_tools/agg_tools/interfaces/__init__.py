"""Interface packages generated at run time from message definitions (no rclpy here)."""

from agg_tools.interfaces.build import InterfaceCache, default_cache_root

__all__ = ["InterfaceCache", "default_cache_root"]
