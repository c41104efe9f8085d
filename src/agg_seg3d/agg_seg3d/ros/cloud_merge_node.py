"""cloud_merge: the clouds of a multi-LiDAR rig, each in its scanner's frame, as one cloud in
`target_frame` (the seed's 15-LiDAR stockpile rig, or any set of scanners).

Subscribes the PointCloud2 topics in `input_topics` and /tf, /tf_static. Each cloud is
moved into `target_frame` with the transform at its stamp (held until the transform
arrives, up to transform_timeout_s, as tf2's message filter does). Clouds whose stamps lie
within sync_tolerance_s form one scan; a scan is published on `output_topic` once every
input has a cloud in it, or, incomplete (diagnosed, naming the missing inputs), when
max_wait_s passes without a new cloud or a newer scan starts. The merged cloud carries
x, y, z in `target_frame`, the fields every input has, `sensor` (uint16: the index in
input_topics of the cloud each point came from) and vp_x, vp_y, vp_z (float32: that scanner's
origin in `target_frame`, PCL's viewpoint, for pile_volume's cell_height surface); it is
stamped with the scan's newest stamp.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
from agg_core.cloudprep import merge_point_sets
from agg_core.errors import UsageError
from agg_core.sync import FrameGroup, PairingEvents, StampPairer
from agg_ros.convert import (
    DEFAULT_MAX_CLOUD_POINTS,
    ConversionError,
    make_header,
    pointcloud2_to_structured,
    stamp_to_ns,
    structured_to_pointcloud2,
)
from agg_ros.diagnostics import NodeDiagnostics
from agg_ros.node import GuardedNode, run_node
from agg_ros.params import declare_dataclass_parameters
from agg_ros.qos import RESULT_QOS
from agg_ros.tf import FrameTransformer
from sensor_msgs.msg import PointCloud2


@dataclass(frozen=True)
class CloudMergeParameters:
    input_topics: tuple[str, ...] = ()
    output_topic: str = "merged/points"
    target_frame: str = "map"
    sync_tolerance_s: float = 0.05
    max_wait_s: float = 2.0
    publish_incomplete: bool = True
    transform_timeout_s: float = 2.0
    max_points: int = DEFAULT_MAX_CLOUD_POINTS
    sensor_qos: str = "auto"


_DESCRIPTIONS = {
    "input_topics": "PointCloud2 topics of the scanners, each in its own frame (x, y, z float in m)",
    "output_topic": "the merged cloud",
    "target_frame": "frame of the merged cloud; each input is transformed into it with /tf and /tf_static",
    "sync_tolerance_s": "clouds whose stamps lie this close belong to one scan",
    "max_wait_s": "a scan still missing inputs is decided after this long without a new cloud",
    "publish_incomplete": "publish a scan that misses inputs (diagnosed) instead of dropping it",
    "transform_timeout_s": "a cloud whose transform has not arrived after this long is given up (diagnosed)",
    "max_points": "larger clouds are refused with a diagnostic before they are decoded",
    "sensor_qos": "sensor inputs: auto (reliable, switched to best effort when a publisher offers only that, as "
                  "most drivers do), reliable or best_effort",
}


class CloudMergeNode(GuardedNode):
    def __init__(self) -> None:
        super().__init__("cloud_merge")
        p = declare_dataclass_parameters(self, CloudMergeParameters, _DESCRIPTIONS)
        if not p.input_topics:
            raise UsageError("parameter input_topics: name the scanners' PointCloud2 topics")
        if len(set(p.input_topics)) != len(p.input_topics):
            raise UsageError(f"parameter input_topics: a topic appears twice in {list(p.input_topics)}")
        if not p.target_frame:
            raise UsageError("parameter target_frame: clouds of several frames merge only into a named frame")
        for name in ("sync_tolerance_s", "max_wait_s", "transform_timeout_s"):
            if not getattr(p, name) > 0:
                raise UsageError(f"parameter {name}={getattr(p, name)}: must be positive")
        self.parameters = p
        self.diagnostics = NodeDiagnostics(self)
        self.pairer = StampPairer(list(p.input_topics), int(p.sync_tolerance_s * 1e9))
        self.last_cloud_wall = time.monotonic()
        self.publisher = self.create_publisher(PointCloud2, p.output_topic, RESULT_QOS)
        self.transformer = FrameTransformer(self, p.target_frame, timeout_s=p.transform_timeout_s,
                                            on_give_up=self._give_up, diagnostics=self.diagnostics)
        for topic in p.input_topics:
            self.create_sensor_subscription(PointCloud2, topic, lambda m, t=topic: self.on_cloud(t, m), mode=p.sensor_qos)
        self.create_timer(min(0.25, p.max_wait_s / 2), self.expire_idle)
        self.get_logger().info(f"merging {len(p.input_topics)} clouds into {p.target_frame!r} on {p.output_topic}")

    def on_cloud(self, topic: str, message: PointCloud2) -> None:
        self.diagnostics.count("received")
        stamp = stamp_to_ns(message.header.stamp)
        try:
            points = pointcloud2_to_structured(message, max_points=self.parameters.max_points)
            names = points.dtype.names or ()
            if any(axis not in names or points.dtype[axis].kind != "f" for axis in "xyz"):
                raise ConversionError("cloud has no float fields x, y, z")
        except ConversionError as error:
            self.diagnostics.diagnose(topic, f"cloud at {stamp} ns refused: {error}", stamp_ns=stamp)
            return
        self.diagnostics.inspect(topic, message)
        self.last_cloud_wall = time.monotonic()
        self.transformer.submit(message.header.frame_id, stamp, (topic, stamp, points), self._transformed)

    def _give_up(self, payload, reason: str) -> None:
        topic, stamp, _ = payload
        self.diagnostics.diagnose(topic, f"cloud at {stamp} ns given up: {reason}", stamp_ns=stamp)

    def _transformed(self, matrix, payload) -> None:
        topic, stamp, points = payload
        self._handle(self.pairer.add(topic, stamp, (points, matrix)))

    def expire_idle(self) -> None:
        if self.pairer.open and self.transformer.held() == 0 and \
                time.monotonic() - self.last_cloud_wall > self.parameters.max_wait_s:
            self._handle(self.pairer.flush())

    def _handle(self, events: PairingEvents) -> None:
        for group in events.complete:
            self._publish(group)
        for group in events.expired:
            missing = group.missing(self.pairer.streams)
            if self.parameters.publish_incomplete:
                self.diagnostics.note("scan", f"scan at {group.stamp_ns} ns merged without {', '.join(missing)} "
                                              f"(no cloud within {self.parameters.sync_tolerance_s:g} s of it)")
                self._publish(group)
            else:
                self.diagnostics.diagnose("scan", f"scan at {group.stamp_ns} ns dropped: no cloud from "
                                                  f"{', '.join(missing)}", inputs=len(group.frames), dropped=True)
        for topic, stamp, _ in events.late + events.duplicate:
            self.diagnostics.diagnose(topic, f"cloud at {stamp} ns left out: its scan was already merged, or the "
                                             "scanner sent two clouds in one scan", stamp_ns=stamp)

    def _publish(self, group: FrameGroup) -> None:
        topics = [t for t in self.pairer.streams if t in group.frames]
        sets = [group.frames[t][1][0] for t in topics]
        matrices = [group.frames[t][1][1] for t in topics]
        try:
            merged = merge_point_sets(sets, matrices, viewpoints=True)
        except ValueError as error:
            self.diagnostics.diagnose("scan", f"scan at {group.stamp_ns} ns not merged: {error}", inputs=len(sets))
            return
        # `sensor` numbers the inputs as configured, also when some are missing from the scan
        merged["sensor"] = np.asarray([self.pairer.streams.index(t) for t in topics], np.uint16)[merged["sensor"]]
        newest = max(stamp for stamp, _ in group.frames.values())
        self.publisher.publish(structured_to_pointcloud2(merged, make_header(self.parameters.target_frame, newest)))
        self.diagnostics.count("answered", len(sets))
        self.get_logger().info(f"scan at {newest} ns: {len(sets)} clouds, {len(merged)} points in "
                               f"{self.parameters.target_frame}")


def main(args=None) -> int:
    return run_node(CloudMergeNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
