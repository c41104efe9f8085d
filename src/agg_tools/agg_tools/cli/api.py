"""Graph queries shared by the verbs (the ros2cli `api` module's role)."""

from __future__ import annotations

import signal
import time

import rclpy
from agg_core.errors import TopicNotFoundError
from agg_ros.node import init_ros
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

__all__ = ["CliNode", "wait_for_topic_type"]


class CliNode:
    """A short-lived node for one verb; a context manager that shuts rclpy down."""

    def __init__(self, name: str, *, own_signals: bool = False, on_stop=None):
        """own_signals: SIGINT/SIGTERM set `stop_requested` (and call on_stop) instead of
        raising, so a verb can finish writing before it exits."""
        init_ros(own_signals=own_signals)
        self.node = Node(name, start_parameter_services=False)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.stop_requested = False
        self._on_stop = on_stop
        if own_signals:
            signal.signal(signal.SIGINT, self._request_stop)
            signal.signal(signal.SIGTERM, self._request_stop)

    def _request_stop(self, _signum, _frame) -> None:
        self.stop_requested = True
        if self._on_stop is not None:
            self._on_stop()

    def on_stop(self, callback) -> None:
        self._on_stop = callback

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(0.05, max(deadline - time.monotonic(), 0)))

    def __enter__(self) -> CliNode:
        return self

    def __exit__(self, *exc) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown()


def wait_for_topic_type(cli: CliNode, topic: str, timeout_s: float) -> str:
    """Type of `topic` once it is on the graph; TopicNotFoundError after timeout_s."""
    name = cli.node.resolve_topic_name(topic)
    deadline = time.monotonic() + timeout_s
    while True:
        types = dict(cli.node.get_topic_names_and_types())
        if name in types and cli.node.get_publishers_info_by_topic(name):
            return types[name][0]
        if time.monotonic() >= deadline:
            known = ", ".join(sorted(types)) or "none"
            raise TopicNotFoundError(f"topic {name} not found on the graph within {timeout_s:g} s "
                                     f"(domain {_domain()}; topics seen: {known})")
        cli.spin_for(0.05)


def _domain() -> str:
    import os
    return os.environ.get("ROS_DOMAIN_ID", "0")
