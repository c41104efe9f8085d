"""`agg launch`: graph files and a process supervisor (no rclpy here)."""

from agg_tools.launch.graph import Graph, NodeSpec, load_graph
from agg_tools.launch.supervisor import Supervisor

__all__ = ["Graph", "NodeSpec", "Supervisor", "load_graph"]
