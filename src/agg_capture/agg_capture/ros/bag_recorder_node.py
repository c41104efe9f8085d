"""bag_recorder: records topics to a rosbag2 MCAP bag as a node of a launch file."""

from __future__ import annotations

import signal
import sys
from dataclasses import dataclass

from agg_core.bag import BagWriter
from agg_core.errors import AggError, ExitCode
from agg_core.ros.node import init_ros
from agg_core.ros.params import declare_dataclass_parameters
from agg_core.ros.recorder import BagRecorder, RecordOptions
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node


@dataclass(frozen=True)
class BagRecorderParameters:
    output: str = ""
    topics: tuple[str, ...] = ()
    all: bool = False
    exclude: str = ""
    compression: str = "none"


_DESCRIPTIONS = {
    "output": "bag folder to create",
    "topics": "topics to record",
    "all": "record every topic but /rosout and /parameter_events",
    "exclude": "with all: regex of topics not to record",
    "compression": "MCAP chunk compression: none, zstd or lz4",
}


class BagRecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("bag_recorder")
        self.parameters = declare_dataclass_parameters(self, BagRecorderParameters, _DESCRIPTIONS)
        p = self.parameters
        if not p.output:
            raise AggError("parameter 'output' is empty: give the bag folder to create")
        if bool(p.topics) == bool(p.all):
            raise AggError("set either 'topics' or 'all'")
        self.writer = BagWriter(p.output, compression=p.compression)
        self.recorder = BagRecorder(self, self.writer, RecordOptions(
            topics=p.topics, all_topics=p.all, exclude=p.exclude or None))


def main(args=None) -> int:
    import rclpy

    init_ros(sys.argv if args is None else args, own_signals=True)
    stop = {"requested": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(requested=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(requested=True))
    node = None
    code = ExitCode.OK
    try:
        node = BagRecorderNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop["requested"]:
            executor.spin_once(timeout_sec=0.05)
        node.recorder.stop_discovery()
        node.recorder.drain(executor)
        node.writer.close()
        node.get_logger().info(f"wrote {node.recorder.stats.messages} messages to {node.parameters.output}")
    except AggError as error:
        (node.get_logger().error(str(error)) if node else print(f"bag_recorder: error: {error}", file=sys.stderr))
        code = error.exit_code
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
