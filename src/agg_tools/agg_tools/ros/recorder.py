"""Record topics of the graph into a rosbag2-compatible MCAP bag, without rosbag2.

Topics are discovered from the graph (polled), subscribed raw (the CDR bytes go to disk
undecoded) with a QoS compatible with every publisher, and a keep-all history so that a
burst is never overwritten before it is written. The message definition of each type is
embedded in the bag's schema.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from agg_core.errors import TypeDefinitionError
from agg_ros.qos import subscription_qos_for
from rclpy.node import Node

from agg_tools.bag import BagWriter
from agg_tools.bag.msgdefs import message_definition
from agg_tools.ros.recorded_qos import qos_to_dict
from agg_tools.ros.types import try_message_class

__all__ = ["BagRecorder", "RecordOptions"]

SYSTEM_TOPICS = re.compile(r"^/(rosout|parameter_events)$")


@dataclass(frozen=True)
class RecordOptions:
    topics: tuple[str, ...] = ()               # fully qualified names; empty with all=True
    all_topics: bool = False
    exclude: str | None = None                 # regex of topics not to record
    include_system_topics: bool = False        # /rosout and /parameter_events with --all
    discovery_period_s: float = 0.1
    # a kill loses at most the messages since the last checkpoint (agg_tools.bag.writer)
    checkpoint_period_s: float = 1.0


@dataclass
class RecordStats:
    messages: int = 0
    bytes: int = 0
    failed: int = 0                      # received but not written (the writer raised, e.g. disk full)
    per_topic: dict[str, int] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)   # topic -> reason
    first_write_s: float | None = None   # time.monotonic() of the first and last write
    last_write_s: float | None = None

    @property
    def write_span_s(self) -> float:
        if self.first_write_s is None or self.last_write_s is None:
            return 0.0
        return self.last_write_s - self.first_write_s


class BagRecorder:
    def __init__(self, node: Node, writer: BagWriter, options: RecordOptions,
                 log: Callable[[str], None] | None = None):
        self.node, self.writer, self.options = node, writer, options
        self.log = log or (lambda text: node.get_logger().info(text))
        self.stats = RecordStats()
        self._subscriptions: dict[str, object] = {}
        self._exclude = re.compile(options.exclude) if options.exclude else None
        self._wanted = {node.resolve_topic_name(t) for t in options.topics}
        self._timer = node.create_timer(options.discovery_period_s, self.discover)
        self._checkpoints = node.create_timer(options.checkpoint_period_s, self.checkpoint)
        self.discover()

    @property
    def subscribed_topics(self) -> list[str]:
        return sorted(self._subscriptions)

    def _selected(self, topic: str) -> bool:
        if self.options.all_topics:
            if not self.options.include_system_topics and SYSTEM_TOPICS.match(topic):
                return False
            return not (self._exclude and self._exclude.search(topic))
        return topic in self._wanted

    def discover(self) -> None:
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._subscriptions or topic in self.stats.skipped or not self._selected(topic):
                continue
            publishers = self.node.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: nothing to record yet
            if len(set(types)) > 1:
                self._skip(topic, f"more than one type on the topic ({', '.join(types)})")
                continue
            type_name = types[0]
            msg_type = try_message_class(type_name)
            if msg_type is None:
                self._skip(topic, f"type {type_name} has no definition here (not installed)")
                continue
            try:
                definition = message_definition(type_name)
            except TypeDefinitionError as error:
                self._skip(topic, str(error))
                continue
            offered = [info.qos_profile for info in publishers]
            qos = subscription_qos_for(offered, depth=1000, keep_all=True)
            type_hash = str(publishers[0].topic_type_hash) if publishers[0].topic_type_hash else ""
            self.writer.add_topic(topic, type_name, definition, [qos_to_dict(p) for p in offered], type_hash)
            self._subscriptions[topic] = self.node.create_subscription(
                msg_type, topic, self._callback_for(topic), qos, raw=True)
            self.log(f"recording {topic} [{type_name}]")

    def checkpoint(self) -> None:
        try:
            self.writer.checkpoint()
        except OSError as error:      # a full disk: keep trying; what is written stays readable
            self.node.get_logger().error(f"checkpoint of the bag failed: {error}")

    def _skip(self, topic: str, reason: str) -> None:
        self.stats.skipped[topic] = reason
        self.log(f"not recording {topic}: {reason}")

    def _callback_for(self, topic: str):
        def on_message(data: bytes, info: dict) -> None:
            received = info.get("received_timestamp") or time.time_ns()
            try:
                self.writer.write(topic, received, data, info.get("source_timestamp") or received)
            except OSError as error:     # keep recording what can be written; say what was not
                self.stats.failed += 1
                self.node.get_logger().error(f"{topic}: message not written: {error}")
                return
            now = time.monotonic()
            if self.stats.first_write_s is None:
                self.stats.first_write_s = now
            self.stats.last_write_s = now
            self.stats.messages += 1
            self.stats.bytes += len(data)
            self.stats.per_topic[topic] = self.stats.per_topic.get(topic, 0) + 1
        return on_message

    def missing_topics(self) -> list[str]:
        return sorted(self._wanted - set(self._subscriptions))

    def stop_discovery(self) -> None:
        self._timer.cancel()

    def drain(self, executor, max_s: float = 60.0) -> None:
        """Write the backlog DDS has already received (the keep-all history), then return.

        Spins without waiting until two consecutive spins take nothing: a backlog is
        written out in full, while a publisher that keeps sending slower than the recorder
        writes does not hold it open. max_s bounds a publisher that outpaces the disk.
        """
        deadline = time.monotonic() + max_s
        idle = 0
        while idle < 2 and time.monotonic() < deadline:
            before = self.stats.messages
            executor.spin_once(timeout_sec=0.002)
            idle = idle + 1 if self.stats.messages == before else 0
        if time.monotonic() >= deadline:
            self.log(f"stopped draining after {max_s:g} s: publishers outpace the recorder")
