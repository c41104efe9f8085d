"""Diagnostics and message accounting for every node: each input ends in exactly one
answer or one diagnostic, and the counters say so.

Statuses go to /diagnostics (diagnostic_msgs/DiagnosticArray) named "<node>: <input>", with
the reason as the message; a summary status "<node>: counters" is published periodically
with received, answered, diagnosed and dropped.
"""

from __future__ import annotations

import threading
from collections import Counter

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["DIAGNOSTICS_TOPIC", "NodeDiagnostics"]

DIAGNOSTICS_TOPIC = "/diagnostics"
_DIAGNOSTICS_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
COUNTERS = ("received", "answered", "diagnosed", "dropped")


class NodeDiagnostics:
    def __init__(self, node: Node, *, period_s: float = 1.0):
        self.node = node
        self.name = node.get_fully_qualified_name()
        self.counters: Counter = Counter({key: 0 for key in COUNTERS})
        self._lock = threading.Lock()
        self.publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, _DIAGNOSTICS_QOS)
        self.timer = node.create_timer(period_s, self.publish_counters) if period_s > 0 else None

    def count(self, key: str, amount: int = 1) -> None:
        with self._lock:                      # callbacks and worker threads both count
            self.counters[key] += amount

    def set(self, key: str, value: int) -> None:
        """For nodes whose core keeps its own tallies (the recorder)."""
        with self._lock:
            self.counters[key] = value

    def _values(self, extra: dict | None = None) -> list[KeyValue]:
        with self._lock:
            counters = {k: self.counters[k] for k in COUNTERS}
        values = {**counters, **(extra or {})}
        return [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]

    def _publish(self, status: DiagnosticStatus) -> None:
        array = DiagnosticArray()
        array.header.stamp = self.node.get_clock().now().to_msg()
        array.status = [status]
        self.publisher.publish(array)

    def diagnose(self, input_name: str, reason: str, *, level: bytes = DiagnosticStatus.WARN, dropped: bool = False,
                 inputs: int = 1, **values) -> None:
        """`inputs` messages that got no answer (0 for a side input, e.g. a calibration
        message, that is not accounted): counted as diagnosed (or dropped by policy), logged
        and published."""
        self.count("dropped" if dropped else "diagnosed", inputs)
        self.node.get_logger().warning(f"{input_name}: {reason}")
        self._publish(DiagnosticStatus(level=level, name=f"{self.name}: {input_name}", message=reason,
                                       hardware_id=self.name, values=self._values(values)))

    def publish_counters(self) -> None:
        self._publish(DiagnosticStatus(level=DiagnosticStatus.OK, name=f"{self.name}: counters", message="ok",
                                       hardware_id=self.name, values=self._values()))
