"""stockpile_seg3d: every visible rock of a stockpile cloud as its own instance (seed ch. 8).

Subscribes `cloud` (sensor_msgs/PointCloud2 with float x, y, z in m; other fields are
ignored, colour too unless `keep_colour`). Per cloud publishes
  instances        agg_msgs/Instance3DArray: per rock its score, the indices into the
                   source cloud, its points and an oriented box, in the cloud's frame
  labelled_cloud   sensor_msgs/PointCloud2 x, y, z, instance_id (uint32, 0: ground or
                   unassigned) of every finite input point, for viewing
Bad clouds (no x/y/z, wrong field types or point step, empty, over the cap, NaN or inf
points) are diagnosed and the next one is served; non-finite points are left out and counted.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
from agg_core.errors import UsageError
from agg_ros.convert import (
    ConversionError,
    pointcloud2_to_structured,
    pointcloud2_to_xyz,
    stamp_to_ns,
    structured_to_pointcloud2,
    xyz_to_pointcloud2,
)
from agg_ros.diagnostics import NodeDiagnostics
from agg_ros.node import run_node
from agg_ros.params import declare_dataclass_parameters
from agg_ros.qos import RESULT_QOS, sensor_input_qos
from agg_ros.worker import BoundedWorker, WorkItem
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from rclpy.node import Node
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import PointCloud2

from agg_msgs.msg import Instance3D, Instance3DArray, OrientedBox
from agg_seg3d.core.stockpile_cloud import CloudConfig, CloudSegmentation, segment_cloud
from agg_seg3d.models.registry import DEFAULT_MODEL, SEGMENTERS, make_segmenter


@dataclass(frozen=True)
class StockpileSeg3DParameters:
    cloud_topic: str = "cloud"
    model: str = DEFAULT_MODEL
    weights: str = ""
    cluster_radius_m: float = 0.0
    score_threshold: float = -1.0
    remove_ground: bool = False
    ground_distance_m: float = 0.01
    density_per_m2: float = 0.0
    keep_colour: bool = False
    max_points: int = 2_000_000
    sensor_qos: bool = False
    queue_depth: int = 2
    drop_policy: str = "oldest"


_DESCRIPTIONS = {
    "cloud_topic": "PointCloud2 to segment (x, y, z float in m)",
    "model": f"segmenter: {', '.join(SEGMENTERS)}",
    "weights": "pointgroup weights file (empty: the committed weights)",
    "cluster_radius_m": "pointgroup clustering radius (0: the value the weights were tuned with)",
    "score_threshold": "pointgroup: proposals scored below this are dropped (negative: the weights' value)",
    "remove_ground": "remove the dominant plane (RANSAC) before segmenting",
    "ground_distance_m": "points this close to the ground plane are ground",
    "density_per_m2": "thin the cloud to about this many points per square metre first (0: off; seed ~25,000)",
    "keep_colour": "copy r, g, b (or rgb) fields of the input into each instance's points",
    "max_points": "larger clouds are refused with a diagnostic",
    "sensor_qos": "subscribe best effort (sensor data) instead of reliable",
    "queue_depth": "clouds waiting to be segmented; beyond it one is dropped (counted, diagnosed)",
    "drop_policy": "which cloud a full queue drops: oldest or newest",
}

_COLOUR_FIELDS = ("r", "g", "b", "rgb", "rgba")


class StockpileSeg3DNode(Node):
    def __init__(self) -> None:
        super().__init__("stockpile_seg3d")
        p = declare_dataclass_parameters(self, StockpileSeg3DParameters, _DESCRIPTIONS)
        if p.max_points < 1 or p.ground_distance_m <= 0 or p.density_per_m2 < 0:
            raise UsageError("parameters max_points and ground_distance_m must be positive, density_per_m2 >= 0")
        self.parameters = p
        self.segmenter = make_segmenter(p.model, p.weights, cluster_radius_m=p.cluster_radius_m or None,
                                        score_threshold=None if p.score_threshold < 0 else p.score_threshold)
        self.config = CloudConfig(remove_ground=p.remove_ground, ground_distance_m=p.ground_distance_m,
                                  density_per_m2=p.density_per_m2)
        self.diagnostics = NodeDiagnostics(self)
        self.worker = BoundedWorker("stockpile_seg3d_worker", self._segment, self.diagnostics, depth=p.queue_depth,
                                    policy=p.drop_policy, what="cloud", why_slow="segmenting is slower than the scans")
        qos = sensor_input_qos(p.sensor_qos)
        self.instances_publisher = self.create_publisher(Instance3DArray, "instances", RESULT_QOS)
        self.labelled_publisher = self.create_publisher(PointCloud2, "labelled_cloud", RESULT_QOS)
        # input last: whoever sees our subscription (a player) finds the outputs announced
        self.create_subscription(PointCloud2, p.cloud_topic, self.on_cloud, qos)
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
        self.worker.submit(WorkItem((xyz, colour, message.header), stamp))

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
        self.instances_publisher.publish(self._instances_message(result, xyz, colour, header))
        finite = np.isfinite(xyz).all(axis=1)
        self.labelled_publisher.publish(xyz_to_pointcloud2(xyz[finite].astype(np.float32), header,
                                                           instance_id=result.labels[finite].astype(np.uint32)))
        self.get_logger().info(f"cloud at {item.stamp_ns} ns: {result.points_finite} points, "
                               f"{len(result.instances)} rocks")

    def _instances_message(self, result: CloudSegmentation, xyz: np.ndarray, colour, header) -> Instance3DArray:
        message = Instance3DArray(header=header, source_point_count=int(result.points_in))
        for rock in result.instances:
            points = xyz[rock.point_indices].astype(np.float32)
            if colour is not None:
                fields = [("x", np.float32), ("y", np.float32), ("z", np.float32)] + \
                         [(n, colour.dtype[n]) for n in colour.dtype.names]
                packed = np.zeros(len(points), fields)
                packed["x"], packed["y"], packed["z"] = points.T
                for name in colour.dtype.names:
                    packed[name] = colour[name][rock.point_indices]
                cloud = structured_to_pointcloud2(packed, header)
            else:
                cloud = xyz_to_pointcloud2(points, header)
            x, y, z, w = Rotation.from_matrix(rock.rotation).as_quat()
            box = OrientedBox(center=Pose(position=Point(x=float(rock.centre_m[0]), y=float(rock.centre_m[1]),
                                                         z=float(rock.centre_m[2])),
                                          orientation=Quaternion(x=float(x), y=float(y), z=float(z), w=float(w))),
                              size_m=Vector3(x=float(rock.size_m[0]), y=float(rock.size_m[1]), z=float(rock.size_m[2])))
            message.instances.append(Instance3D(header=header, id=int(rock.id), score=float(rock.score), label="rock",
                                                point_indices=rock.point_indices.astype(np.uint32).tolist(),
                                                points=cloud, bbox=box))
        return message


def main(args=None) -> int:
    return run_node(StockpileSeg3DNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
