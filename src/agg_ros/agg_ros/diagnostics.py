"""Diagnostics and message accounting for every node: each input ends in exactly one
answer or one diagnostic, and the counters say so, over every life of the node.

Statuses go to /diagnostics (diagnostic_msgs/DiagnosticArray) named "<node>: <input>", with
the reason as the message; a summary status "<node>: counters" is published periodically
with received, answered, diagnosed, dropped and lives.

Restarts: where the environment names a state folder (AGG_NODE_STATE_DIR, set by `agg
launch` for every node it supervises), the counters are written there on every change, and a
restarted process carries them on: the inputs its previous life had received but not
answered when it died are diagnosed at start-up, so that received = answered + diagnosed +
dropped holds summed over the node's lives.
"""

from __future__ import annotations

import json
import os
import threading
from collections import Counter
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from agg_ros.convert import input_oddities, stamp_to_ns

__all__ = ["COUNTERS", "DIAGNOSTICS_TOPIC", "STATE_DIR_ENV", "NodeDiagnostics", "state_file_for"]

DIAGNOSTICS_TOPIC = "/diagnostics"
STATE_DIR_ENV = "AGG_NODE_STATE_DIR"
_DIAGNOSTICS_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
COUNTERS = ("received", "answered", "diagnosed", "dropped")


def state_file_for(state_dir: str | Path, node_name: str) -> Path:
    """Where a node of this fully qualified name keeps its counters in `state_dir`."""
    return Path(state_dir) / f"{node_name.strip('/').replace('/', '__') or 'node'}.counters.json"


class NodeDiagnostics:
    def __init__(self, node: Node, *, period_s: float = 1.0, sink: bool = False):
        self.node = node
        # a sink (the recorder) takes in whatever the graph publishes, its own diagnostics too:
        # its counters never stand still, so `agg launch` does not wait for them to (Supervisor)
        self.sink = sink
        self.name = node.get_fully_qualified_name()
        self.counters: Counter = Counter({key: 0 for key in COUNTERS})
        self.lives = 1
        self._lock = threading.Lock()
        self._last_stamps: dict[str, int] = {}
        self.publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, _DIAGNOSTICS_QOS)
        state_dir = os.environ.get(STATE_DIR_ENV, "")
        self.state_path = state_file_for(state_dir, self.name) if state_dir else None
        unanswered = self._resume()
        if unanswered > 0:
            self.diagnose("restart", f"{unanswered} input(s) received by this node's previous life (life "
                          f"{self.lives - 1}) were never answered: it ended before answering them",
                          level=DiagnosticStatus.ERROR, inputs=unanswered)
        self._persist()
        self.timer = node.create_timer(period_s, self.publish_counters) if period_s > 0 else None

    # -- counters, carried over restarts ----------------------------------------------------------
    def _resume(self) -> int:
        """Take the counters of an earlier life from the state file; the inputs it left unanswered."""
        if self.state_path is None or not self.state_path.is_file():
            return 0
        try:
            previous = json.loads(self.state_path.read_text())
            counters = {key: int(previous["counters"][key]) for key in COUNTERS}
            lives = int(previous["lives"])
        except (OSError, ValueError, KeyError, TypeError) as error:
            self.node.get_logger().warning(f"{self.state_path}: counters of the previous life unreadable ({error}); "
                                           "counting from 0")
            return 0
        self.counters.update(counters)
        self.lives = lives + 1
        return counters["received"] - counters["answered"] - counters["diagnosed"] - counters["dropped"]

    def _persist(self) -> None:
        """Called with the lock held or before any thread runs: atomic replace, so a kill
        between two writes leaves the previous state whole."""
        if self.state_path is None:
            return
        state = {"node": self.name, "pid": os.getpid(), "lives": self.lives, "sink": self.sink,
                 "counters": {key: self.counters[key] for key in COUNTERS}}
        temporary = self.state_path.with_suffix(".tmp")
        try:
            temporary.write_text(json.dumps(state))
            temporary.replace(self.state_path)
        except OSError as error:          # accounting must never stop the node
            self.node.get_logger().warning(f"{self.state_path}: counters not saved ({error})")
            self.state_path = None

    def count(self, key: str, amount: int = 1) -> None:
        with self._lock:                      # callbacks and worker threads both count
            self.counters[key] += amount
            self._persist()

    def set(self, key: str, value: int) -> None:
        """For nodes whose core keeps its own tallies (the recorder)."""
        with self._lock:
            if self.counters[key] != value:
                self.counters[key] = value
                self._persist()

    def counter(self, key: str) -> int:
        with self._lock:
            return self.counters[key]

    # -- statuses ------------------------------------------------------------------------------------
    def _values(self, extra: dict | None = None) -> list[KeyValue]:
        with self._lock:
            counters = {k: self.counters[k] for k in COUNTERS}
        values = {**counters, "lives": self.lives, **(extra or {})}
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
        if inputs:
            self.count("dropped" if dropped else "diagnosed", inputs)
        self.node.get_logger().warning(f"{input_name}: {reason}")
        self._publish(DiagnosticStatus(level=level, name=f"{self.name}: {input_name}", message=reason,
                                       hardware_id=self.name, values=self._values(values)))

    def note(self, input_name: str, reason: str, **values) -> None:
        """Something odd about an input that is still answered: published, not counted."""
        self.diagnose(input_name, reason, inputs=0, **values)

    def inspect(self, input_name: str, message, *, stamps: bool = True) -> None:
        """Note what is odd about an accepted Image or PointCloud2: a stamp of 0, one that
        repeats or goes back from the previous on this input (unless `stamps` is false: a
        node whose synchroniser already diagnoses them), data beyond its layout."""
        stamp = stamp_to_ns(message.header.stamp)
        with self._lock:
            previous = self._last_stamps.get(input_name) if stamps else None
            self._last_stamps[input_name] = max(stamp, previous) if previous is not None else stamp
        problems = []
        if stamp == 0:
            problems.append("stamp is 0 (the driver sets no time)")
        elif previous is not None and stamp == previous:
            problems.append(f"stamp {stamp} ns repeats the previous one on this input")
        elif previous is not None and stamp < previous:
            problems.append(f"stamp {stamp} ns is {(previous - stamp) / 1e6:.1f} ms before the latest one seen "
                            f"({previous} ns): out of order")
        problems += input_oddities(message)
        for problem in problems:
            self.note(input_name, f"{input_name} at {stamp} ns: {problem}", stamp_ns=stamp)

    def publish_counters(self) -> None:
        self._publish(DiagnosticStatus(level=DiagnosticStatus.OK, name=f"{self.name}: counters", message="ok",
                                       hardware_id=self.name, values=self._values()))
