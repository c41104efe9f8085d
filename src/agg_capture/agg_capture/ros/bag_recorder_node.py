"""bag_recorder: records topics to a rosbag2 MCAP bag as a node of a launch file."""

from __future__ import annotations

import signal
import sys
from dataclasses import dataclass

from agg_core.errors import AggError
from agg_ros.diagnostics import NodeDiagnostics
from agg_ros.node import GuardedNode, run_node
from agg_ros.params import declare_dataclass_parameters
from agg_tools.bag import BagWriter
from agg_tools.ros.recorder import BagRecorder, RecordOptions
from rclpy.executors import SingleThreadedExecutor


@dataclass(frozen=True)
class BagRecorderParameters:
    output: str = ""
    topics: tuple[str, ...] = ()
    all: bool = False
    exclude: str = ""
    compression: str = "none"
    max_bag_size: int = 0
    max_bag_duration_s: float = 0.0


_DESCRIPTIONS = {
    "output": "bag folder to create",
    "topics": "topics to record",
    "all": "record every topic but /rosout and /parameter_events",
    "exclude": "with all: regex of topics not to record",
    "compression": "MCAP chunk compression: none, zstd or lz4",
    "max_bag_size": "split into a new file when one reaches this many bytes (0: never), as rosbag2 does",
    "max_bag_duration_s": "split into a new file when one spans this many seconds (0: never)",
}


class BagRecorderNode(GuardedNode):
    def __init__(self) -> None:
        super().__init__("bag_recorder")
        self.parameters = declare_dataclass_parameters(self, BagRecorderParameters, _DESCRIPTIONS)
        p = self.parameters
        if not p.output:
            raise AggError("parameter 'output' is empty: give the bag folder to create")
        if bool(p.topics) == bool(p.all):
            raise AggError("set either 'topics' or 'all'")
        self.writer = BagWriter(p.output, compression=p.compression, max_file_bytes=p.max_bag_size,
                                max_file_s=p.max_bag_duration_s)
        self.recorder = BagRecorder(self, self.writer, RecordOptions(
            topics=p.topics, all_topics=p.all, exclude=p.exclude or None))
        # every message received is written (answered) or, if the writer failed, diagnosed
        self.diagnostics = NodeDiagnostics(self, period_s=0, sink=True)
        self.create_timer(1.0, self.publish_counters)

    def publish_counters(self) -> None:
        stats = self.recorder.stats
        self.diagnostics.set("received", stats.messages + stats.failed)
        self.diagnostics.set("answered", stats.messages)
        self.diagnostics.set("diagnosed", stats.failed)
        self.diagnostics.publish_counters()


def _record(node: BagRecorderNode) -> None:
    stop = {"requested": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(requested=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(requested=True))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop["requested"]:
            executor.spin_once(timeout_sec=0.05)
        node.recorder.stop_discovery()
        node.recorder.drain(executor)
    finally:
        node.writer.close()  # whatever happened, what was received is on disk
    node.get_logger().info(f"wrote {node.recorder.stats.messages} messages to {node.parameters.output}")


def main(args=None) -> int:
    return run_node(BagRecorderNode, sys.argv if args is None else args, task=_record, own_signals=True)
