"""Play a rosbag2 bag onto the graph, as `ros2 bag play` does, without rosbag2.

Messages are published as their recorded CDR bytes (no decode), with each topic's recorded
QoS. Before the first message the player waits for subscribers to match; under reliable
QoS it keeps at most half a history's worth of messages unacknowledged (so a slow
subscriber throttles the player instead of losing samples from the publisher's history)
and, at the end, lingers until reliable subscribers have acknowledged everything.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from agg_core.errors import TopicNotFoundError, TypeDefinitionError, UsageError
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from agg_tools.bag import BagReader
from agg_tools.ros.recorded_qos import playback_qos
from agg_tools.ros.types import message_class

__all__ = ["BagPlayer", "PlayOptions", "PlayStats", "parse_topic_subscribers"]


_HISTORY_BUDGET_BYTES = 64 * 1024 * 1024
#: after the last best-effort message, time for the transport to send it before the player exits
BEST_EFFORT_GRACE_S = 1.0
_MAX_DEPTH = 1000


@dataclass(frozen=True)
class PlayOptions:
    rate: float = 1.0                      # playback speed factor (2.0 = twice as fast)
    loop: bool = False                     # play again from the start until interrupted
    topics: tuple[str, ...] | None = None  # bag topics to play (None: all)
    start_offset_s: float = 0.0            # skip this much of the bag's beginning
    duration_s: float | None = None        # play only this much of the bag
    wait_for_subscribers_s: float = 10.0   # max wait for every topic to have min_subscribers
    min_subscribers: int = 1               # matched subscribers each topic waits for
    linger_s: float = 30.0                 # max wait for reliable subscribers to acknowledge
    delay_s: float = 0.0                   # after the subscribers matched, wait this long: recorders
                                           # of downstream nodes' outputs discover those publishers
    # graph topics (any node's, not only the bag's) that must have this many subscribers before
    # the first message, within wait_for_subscribers_s: the downstream nodes and the recorder
    # up and subscribed to each other's outputs, instead of a guessed delay
    wait_for_topics: tuple[tuple[str, int], ...] = ()
    remap: dict[str, str] = field(default_factory=dict)  # bag topic -> published topic
    clock_hz: float = 0.0                  # publish the bag's time on /clock this often (0: no /clock)

    def __post_init__(self) -> None:
        if not self.rate > 0:
            raise UsageError(f"--rate must be positive, got {self.rate}")
        if self.start_offset_s < 0:
            raise UsageError(f"--start must not be negative, got {self.start_offset_s}")
        if self.min_subscribers < 0:
            raise UsageError(f"--subscribers must not be negative, got {self.min_subscribers}")
        if self.delay_s < 0:
            raise UsageError(f"--delay must not be negative, got {self.delay_s}")
        if self.clock_hz < 0 or self.clock_hz > 10_000:
            raise UsageError(f"--clock must be a rate in Hz between 0 and 10000, got {self.clock_hz}")
        if self.duration_s is not None and self.duration_s < 0:
            raise UsageError(f"--duration must not be negative, got {self.duration_s}")
        for topic, count in self.wait_for_topics:
            if not topic or count < 1:
                raise UsageError(f"--wait-for {topic}:{count}: a topic and at least 1 subscriber")


def parse_topic_subscribers(items, *, source: str = "--wait-for") -> tuple[tuple[str, int], ...]:
    """TOPIC or TOPIC:N items (--wait-for, the bag_player's wait_for_topics: `source` names
    it in an error) as (topic, N) pairs; N defaults to 1."""
    pairs = []
    for item in items:
        topic, _, count = str(item).rpartition(":") if ":" in str(item) else (str(item), "", "1")
        try:
            number = int(count)
        except ValueError:
            raise UsageError(f"{source} {item!r}: write TOPIC or TOPIC:N (N subscribers, a whole number)") from None
        if not topic or number < 1:
            raise UsageError(f"{source} {item!r}: write TOPIC or TOPIC:N with N at least 1")
        pairs.append((topic, number))
    return tuple(pairs)


@dataclass
class PlayStats:
    messages: int = 0
    bytes: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0
    unacknowledged_topics: list[str] = field(default_factory=list)
    unmatched_topics: list[str] = field(default_factory=list)
    bag_start_ns: int | None = None           # the bag's first log time
    last_log_time_ns: int | None = None       # log time of the last message published

    @property
    def resume_offset_s(self) -> float | None:
        """--start that plays on right after the last published message (ns exact when
        printed with nine decimals)."""
        if self.bag_start_ns is None or self.last_log_time_ns is None:
            return None
        return (self.last_log_time_ns + 1 - self.bag_start_ns) / 1e9


@dataclass
class _Output:
    publisher: object
    reliable: bool
    window: int               # unacknowledged messages allowed before waiting for acks
    pending: int = 0
    pending_best_effort: bool = False   # a best-effort message was published


class _BagClock:
    """/clock as `ros2 bag play --clock` publishes it: the bag's time, advancing with the
    playback rate from the first message on (paused at it before), at `hz`, best effort with
    depth 1 (rclcpp's ClockQoS; rclpy's TimeSource subscribes best effort). Nodes started
    with use_sim_time then run on the bag's time."""

    def __init__(self, node: Node, hz: float, rate: float) -> None:
        from rclpy.qos import QoSProfile
        from rosgraph_msgs.msg import Clock

        self._clock_type = Clock
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
        self._publisher = node.create_publisher(Clock, "/clock", qos)
        self._period, self._rate = 1.0 / hz, rate
        self._origin: tuple[float, int] | None = None        # (wall, bag ns)
        self._held_ns: int | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="bag_clock", daemon=True)
        self._thread.start()

    def hold(self, bag_ns: int) -> None:
        """Stand still at `bag_ns` (before the first message, between loops)."""
        self._origin, self._held_ns = None, bag_ns

    def start(self, bag_ns: int) -> None:
        self._origin = (time.monotonic(), bag_ns)
        self.publish_now()

    def now_ns(self) -> int | None:
        if self._origin is None:
            return self._held_ns
        wall, bag = self._origin
        return bag + int((time.monotonic() - wall) * self._rate * 1e9)

    def publish_now(self) -> None:
        ns = self.now_ns()
        if ns is None:
            return
        message = self._clock_type()
        message.clock.sec, message.clock.nanosec = divmod(ns, 1_000_000_000)
        self._publisher.publish(message)

    def _run(self) -> None:
        while not self._stop.wait(self._period):
            self.publish_now()

    def stop(self) -> None:
        if self._origin is not None:
            self._held_ns, self._origin = self.now_ns(), None
        self._stop.set()
        self._thread.join(timeout=1.0)


class BagPlayer:
    """Publishes the messages of `reader` from `node`."""

    def __init__(self, node: Node, reader: BagReader, options: PlayOptions,
                 log: Callable[[str], None] | None = None):
        self.node, self.reader, self.options = node, reader, options
        self.log = log or (lambda text: node.get_logger().info(text))
        self.stop_requested = False
        selected = list(options.topics) if options.topics else list(reader.topics)
        unknown = [t for t in selected if t not in reader.topics]
        if unknown:
            raise TopicNotFoundError(f"{reader.path}: no topic {', '.join(unknown)} in the bag "
                                     f"(it has {', '.join(sorted(reader.topics)) or 'none'})")
        self.topics = [t for t in selected if reader.topics[t].message_count > 0 or options.topics]
        self.outputs: dict[str, _Output] = {}
        failures = []
        for name in self.topics:
            info = reader.topics[name]
            if info.serialization_format != "cdr":
                failures.append(f"{name}: serialization '{info.serialization_format}' is not cdr")
                continue
            try:
                msg_type = message_class(info.type, info.message_definition, log=self.log)
            except TypeDefinitionError as error:
                failures.append(f"{name}: {error}")
                continue
            qos = playback_qos(info.offered_qos_profiles)
            reliable = qos.reliability == ReliabilityPolicy.RELIABLE
            if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                window = max(qos.depth, 1)  # the depth is what late joiners get: keep it as recorded
            else:
                # A deeper keep-last history lets the player run ahead of reliable
                # subscribers' acknowledgements without overwriting unacknowledged samples;
                # it is bounded by a memory budget per topic.
                qos.depth = max(qos.depth, min(_MAX_DEPTH, _HISTORY_BUDGET_BYTES // max(self._first_size(name), 1)))
                window = max(qos.depth // 2, 1)
            publisher = node.create_publisher(msg_type, options.remap.get(name, name), qos)
            self.outputs[name] = _Output(publisher, reliable, window=window)
        # a bag from a real robot holds topics we cannot publish (service events, types with
        # no definition, other serialisations): like ros2 bag play, play the rest and say what
        # was left out. Topics the user named, or a bag with nothing playable, are errors.
        if failures and (options.topics or not self.outputs):
            raise TypeDefinitionError("cannot play " + "; ".join(failures))
        for failure in failures:
            self.log(f"not playing {failure}")
        self.topics = [t for t in self.topics if t in self.outputs]
        self.clock = _BagClock(node, options.clock_hz, options.rate) if options.clock_hz > 0 else None

    def _first_size(self, topic: str) -> int:
        for message in self.reader.messages(topics=[topic]):
            return len(message.data)
        return 1

    def request_stop(self) -> None:
        self.stop_requested = True

    def wait_for_subscribers(self) -> list[str]:
        """Wait until every topic has a matched subscriber and every wait_for_topics topic its
        subscribers in the graph; returns those still short."""
        deadline = time.monotonic() + self.options.wait_for_subscribers_s
        while True:
            unmatched = [n for n, o in self.outputs.items()
                         if o.publisher.get_subscription_count() < self.options.min_subscribers]
            for topic, count in self.options.wait_for_topics:
                found = self.node.count_subscribers(topic)
                if found < count:
                    unmatched.append(f"{topic} ({found} of {count} subscribers)")
            if not unmatched or time.monotonic() >= deadline or self.stop_requested:
                return unmatched
            time.sleep(0.01)

    def play(self) -> PlayStats:
        stats = PlayStats()
        if self.clock is not None:
            # the bag's start time on /clock from the first moment, paused, as rosbag2 does
            self.clock.hold(self.reader.time_bounds_ns()[0] + round(self.options.start_offset_s * 1e9))
        stats.unmatched_topics = self.wait_for_subscribers()
        if stats.unmatched_topics:
            self.log(f"fewer than {self.options.min_subscribers} subscriber(s), or than waited for, after "
                     f"{self.options.wait_for_subscribers_s:g} s on "
                     f"{', '.join(stats.unmatched_topics)}; playing anyway")
        deadline = time.monotonic() + self.options.delay_s
        while time.monotonic() < deadline and not self.stop_requested:
            time.sleep(0.01)
        first_ns = last_ns = None
        begin_ns, _ = self.reader.time_bounds_ns()
        stats.bag_start_ns = begin_ns

        if self.options.start_offset_s > 0 or self.options.duration_s is not None:
            first_ns = begin_ns + round(self.options.start_offset_s * 1e9)
            if self.options.duration_s is not None:
                last_ns = first_ns + int(self.options.duration_s * 1e9)
        start_wall = time.monotonic()
        try:
            while not self.stop_requested:
                self._play_once(first_ns, last_ns, stats)
                if not self.options.loop:
                    break
        finally:
            stats.unacknowledged_topics = self.linger()
            stats.wall_s = time.monotonic() - start_wall
            if self.clock is not None:
                self.clock.stop()
        return stats

    def _play_once(self, first_ns: int | None, last_ns: int | None, stats: PlayStats) -> None:
        rate = self.options.rate
        origin_wall = None
        origin_bag = None
        for message in self.reader.messages(topics=list(self.outputs), start_ns=first_ns, end_ns=last_ns):
            if self.stop_requested:
                return
            if origin_wall is None:
                origin_wall, origin_bag = time.monotonic(), message.log_time_ns
                if self.clock is not None:
                    self.clock.start(origin_bag)
            due = origin_wall + (message.log_time_ns - origin_bag) / 1e9 / rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            output = self.outputs[message.topic]
            output.publisher.publish(message.data)
            stats.messages += 1
            stats.last_log_time_ns = message.log_time_ns
            stats.bytes += len(message.data)
            stats.per_topic[message.topic] = stats.per_topic.get(message.topic, 0) + 1
            output.pending_best_effort = not output.reliable
            if output.reliable:
                output.pending += 1
                if output.pending >= output.window:
                    # Flow control: a publisher's keep-last history would overwrite samples a
                    # slow reliable subscriber has not acknowledged yet.
                    output.publisher.wait_for_all_acked(Duration(seconds=self.options.linger_s))
                    output.pending = 0

    def linger(self) -> list[str]:
        """Wait for reliable subscribers to acknowledge all; returns topics that did not. Best
        effort has no acknowledgements: the transport sends the last messages from its own
        thread after publish() returns, so a player that exits at once loses them on a loaded
        machine; it waits BEST_EFFORT_GRACE_S for them instead."""
        waiting = []
        deadline = time.monotonic() + self.options.linger_s
        if any(not o.reliable and o.pending_best_effort and o.publisher.get_subscription_count()
               for o in self.outputs.values()):
            time.sleep(min(BEST_EFFORT_GRACE_S, self.options.linger_s))
        for name, output in self.outputs.items():
            if not output.reliable or output.publisher.get_subscription_count() == 0:
                continue
            remaining = max(deadline - time.monotonic(), 0.0)
            if not output.publisher.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))):
                waiting.append(name)
            output.pending = 0
        return waiting
