"""stockpile_seg3d: every visible rock of a stockpile cloud as its own instance (seed ch. 8).

Subscribes `cloud` (sensor_msgs/PointCloud2 with float x, y, z in m; other fields are
ignored, colour too unless `keep_colour`). Per cloud publishes
  instances        agg_msgs/Instance3DArray: per rock its score, the indices into the
                   source cloud, its points and an oriented box, in the cloud's frame
  labelled_cloud   sensor_msgs/PointCloud2 x, y, z, instance_id (uint32, 0: ground or
                   unassigned) of every finite input point, for viewing
With `target_frame` set, each cloud is first transformed into that frame with /tf and
/tf_static (a scanner's cloud in its own frame lands in the map) and the results are in it.
Bad clouds (no x/y/z, wrong field types or point step, empty, over max_points) are refused
with a diagnostic and the next one is served; non-finite points and points beyond
max_range_m are left out and counted; a cloud over point_budget is voxel-thinned to it.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
from agg_core.errors import UsageError
from agg_core.frames import transform_points
from agg_ros.agg_convert import instances3d_to_msg
from agg_ros.convert import (
    DEFAULT_MAX_CLOUD_POINTS,
    ConversionError,
    make_header,
    pointcloud2_to_structured,
    pointcloud2_to_xyz,
    stamp_to_ns,
    xyz_to_pointcloud2,
)
from agg_ros.diagnostics import NodeDiagnostics
from agg_ros.node import GuardedNode, run_node
from agg_ros.params import declare_dataclass_parameters
from agg_ros.qos import RESULT_QOS
from agg_ros.tf import FrameTransformer
from agg_ros.worker import BoundedWorker, WorkItem
from sensor_msgs.msg import PointCloud2

from agg_msgs.msg import Instance3DArray
from agg_seg3d.core.stockpile_cloud import CloudConfig, segment_cloud
from agg_seg3d.models.registry import DEFAULT_MODEL, SEGMENTERS, make_segmenter


@dataclass(frozen=True)
class StockpileSeg3DParameters:
    cloud_topic: str = "cloud"
    model: str = DEFAULT_MODEL
    weights: str = ""
    # pointgroup decoding (unset: the value the weights were tuned with)
    cluster_radius_m: float | None = None
    score_threshold: float | None = None
    remove_ground: bool = False
    ground_distance_m: float = 0.01
    density_per_m2: float = 0.0
    keep_colour: bool = False
    point_budget: int = CloudConfig.point_budget
    max_range_m: float = CloudConfig.max_range_m
    max_points: int = DEFAULT_MAX_CLOUD_POINTS
    target_frame: str = ""
    transform_timeout_s: float = 2.0
    sensor_qos: str = "auto"
    queue_depth: int = 2
    drop_policy: str = "oldest"


_DESCRIPTIONS = {
    "cloud_topic": "PointCloud2 to segment (x, y, z float in m)",
    "model": f"segmenter: {', '.join(SEGMENTERS)}",
    "weights": "pointgroup weights file (empty: the committed weights)",
    "cluster_radius_m": "pointgroup clustering radius in m (unset: the value the weights were tuned with)",
    "score_threshold": "pointgroup: proposals scored below this are dropped (unset: the weights' value)",
    "remove_ground": "remove the dominant plane (RANSAC) before segmenting",
    "ground_distance_m": "points this close to the ground plane are ground",
    "density_per_m2": "thin the cloud to about this many points per square metre first (0: off; seed ~25,000)",
    "keep_colour": "copy r, g, b (or rgb) fields of the input into each instance's points",
    "point_budget": "clouds with more points are voxel-thinned to at most this many before segmenting (diagnosed; "
                    "labels carried back to every point): the per-cloud time budget",
    "max_range_m": "points farther than this from the cloud's frame origin are left out (diagnosed)",
    "max_points": "larger clouds are refused with a diagnostic before they are decoded",
    "target_frame": "segment in this frame: each cloud is transformed into it with /tf and /tf_static, held until "
                    "its transform arrives (empty: the cloud's own frame)",
    "transform_timeout_s": "with target_frame: a cloud whose transform has not arrived after this long is given up "
                           "(diagnosed)",
    "sensor_qos": "sensor inputs: auto (reliable, switched to best effort when a publisher offers only that, as "
                  "most drivers do), reliable or best_effort",
    "queue_depth": "clouds waiting to be segmented; beyond it one is dropped (counted, diagnosed)",
    "drop_policy": "which cloud a full queue drops: oldest or newest",
}

_COLOUR_FIELDS = ("r", "g", "b", "rgb", "rgba")


class StockpileSeg3DNode(GuardedNode):
    def __init__(self) -> None:
        super().__init__("stockpile_seg3d")
        p = declare_dataclass_parameters(self, StockpileSeg3DParameters, _DESCRIPTIONS)
        if p.max_points < 1:
            raise UsageError(f"parameter max_points={p.max_points}: must be positive")
        self.parameters = p
        self.segmenter = make_segmenter(p.model, p.weights, cluster_radius_m=p.cluster_radius_m,
                                        score_threshold=p.score_threshold)
        try:
            self.config = CloudConfig(remove_ground=p.remove_ground, ground_distance_m=p.ground_distance_m,
                                      density_per_m2=p.density_per_m2, point_budget=p.point_budget,
                                      max_range_m=p.max_range_m)
        except ValueError as error:
            raise UsageError(f"parameters: {error}") from None
        self.diagnostics = NodeDiagnostics(self)
        self.worker = BoundedWorker("stockpile_seg3d_worker", self._segment, self.diagnostics, depth=p.queue_depth,
                                    policy=p.drop_policy, what="cloud", why_slow="segmenting is slower than the scans")
        self.instances_publisher = self.create_publisher(Instance3DArray, "instances", RESULT_QOS)
        self.labelled_publisher = self.create_publisher(PointCloud2, "labelled_cloud", RESULT_QOS)
        self.transformer = FrameTransformer(self, p.target_frame, timeout_s=p.transform_timeout_s,
                                            on_give_up=self._give_up, diagnostics=self.diagnostics)
        # input last: whoever sees our subscription (a player) finds the outputs announced
        self.create_sensor_subscription(PointCloud2, p.cloud_topic, self.on_cloud, mode=p.sensor_qos)
        self.get_logger().info(f"stockpile clouds on {p.cloud_topic}: model {p.model}, ground removal "
                               f"{'on' if p.remove_ground else 'off'}, density "
                               f"{p.density_per_m2 or 'as given'}")

    def on_cloud(self, message: PointCloud2) -> None:
        self.diagnostics.count("received")
        stamp = stamp_to_ns(message.header.stamp)
        try:
            # the one conversion every cloud consumer uses: layout, x/y/z present and float
            xyz = pointcloud2_to_xyz(message, skip_nans=False, max_points=self.parameters.max_points).astype(np.float64)
            if len(xyz) == 0:
                raise ConversionError("empty cloud (0 points)")
            colour = None
            if self.parameters.keep_colour:
                points = pointcloud2_to_structured(message, max_points=self.parameters.max_points)
                present = [n for n in _COLOUR_FIELDS if n in (points.dtype.names or ())]
                colour = points[present] if present else None
        except ConversionError as error:
            self.diagnostics.diagnose("cloud", f"cloud at {stamp} ns refused: {error}", stamp_ns=stamp)
            return
        self.diagnostics.inspect("cloud", message)
        self.transformer.submit(message.header.frame_id, stamp, (xyz, colour, message.header), self._transformed)

    def _transformed(self, matrix, payload) -> None:
        xyz, colour, header = payload
        if matrix is not None:
            xyz = transform_points(matrix, xyz)
            header = make_header(self.parameters.target_frame, stamp_to_ns(header.stamp))
        self.worker.submit(WorkItem((xyz, colour, header), stamp_to_ns(header.stamp)))

    def _give_up(self, payload, reason: str) -> None:
        stamp = stamp_to_ns(payload[2].stamp)
        self.diagnostics.diagnose("cloud", f"cloud at {stamp} ns given up: {reason}", stamp_ns=stamp)

    def destroy_node(self) -> None:
        self.worker.stop()
        super().destroy_node()

    def _segment(self, item: WorkItem) -> None:
        xyz, colour, header = item.payload
        result = segment_cloud(xyz, self.segmenter, self.config)
        self.diagnostics.count("answered")
        for problem in result.problems:
            self.diagnostics.diagnose("cloud", f"cloud at {item.stamp_ns} ns: {problem}", inputs=0,
                                      stamp_ns=item.stamp_ns)
        self.instances_publisher.publish(instances3d_to_msg(result, xyz, header, colour=colour))
        finite = np.isfinite(xyz).all(axis=1)
        self.labelled_publisher.publish(xyz_to_pointcloud2(xyz[finite].astype(np.float32), header,
                                                           instance_id=result.labels[finite].astype(np.uint32)))
        self.get_logger().info(f"cloud at {item.stamp_ns} ns: {result.points_finite} points, "
                               f"{len(result.instances)} rocks")


def main(args=None) -> int:
    return run_node(StockpileSeg3DNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
