"""shape_completion: every segmented rock's unseen side predicted, measured and reported (seed
ch. 9 and 10).

Subscribes `instances` (agg_msgs/Instance3DArray, e.g. from stockpile_seg3d). Optionally also
`source_cloud_topic` (the segmented PointCloud2): instances that carry only point indices,
no points, take theirs from the cloud with the same stamp. Per instance array publishes
  completed         agg_msgs/CompletedShapeArray: per rock the partial and completed clouds
                    (an accepted rock's completion is `completion_views` turns united),
                    shape percentage, accepted (SP >= threshold and the instance's score >=
                    min_instance_score), 3D morphology, mass (raw,
                    and corrected when a volume correction is asked), or the diagnostic
  completed_cloud   sensor_msgs/PointCloud2 x, y, z, instance_id, accepted (uint8) of all
                    completed rocks, for viewing
  gradation         agg_msgs/GradationReport per metric (ESD and 3D FER by count, mass by
                    mass) of the accepted rocks of this pile; rejected_count says how many
                    the SP filter (or a diagnostic) left out
A rock that cannot be completed (too few points, a degenerate partial, no points and no
cloud) gets a diagnostic; the rest of the pile is reported.
"""

from __future__ import annotations

import sys
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from agg_core.errors import UsageError
from agg_core.ros.agg_convert import gradation_to_msg, morphology3d_to_msg
from agg_core.ros.convert import ConversionError, pointcloud2_to_xyz, stamp_to_ns, xyz_to_pointcloud2
from agg_core.ros.diagnostics import NodeDiagnostics
from agg_core.ros.node import run_node
from agg_core.ros.params import declare_dataclass_parameters
from agg_core.ros.qos import RESULT_QOS
from agg_core.ros.worker import BoundedWorker, WorkItem
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2

from agg_complete.core.completion import ShapeCompleter
from agg_complete.core.stockpile import VOLUME_CORRECTIONS, StockpileAnalysis, StockpileConfig, analyse_instances
from agg_msgs.msg import CompletedShape, CompletedShapeArray, GradationReport, Instance3DArray, VolumeCorrection


@dataclass(frozen=True)
class ShapeCompletionParameters:
    instances_topic: str = "instances"
    source_cloud_topic: str = ""
    weights: str = ""
    # the analysis' defaults, the settings the evaluation measured (one place: StockpileConfig)
    sp_threshold: float = StockpileConfig.sp_threshold
    min_instance_score: float = StockpileConfig.min_instance_score
    sp_directions: int = StockpileConfig.sp_directions
    specific_gravity: float = StockpileConfig.specific_gravity
    min_points: int = StockpileConfig.min_points
    volume_correction: str = StockpileConfig.volume_correction
    clean_partial: bool = StockpileConfig.clean_partial
    partial_std_ratio: float = StockpileConfig.partial_std_ratio
    smooth_partial_neighbours: int = StockpileConfig.smooth_partial_neighbours
    completion_views: int = StockpileConfig.completion_views
    hull_with_observed: bool = StockpileConfig.hull_with_observed
    completed_std_ratio: float = StockpileConfig.completed_std_ratio
    sample_id: str = ""
    max_points_per_rock: int = 200_000
    queue_depth: int = 2
    drop_policy: str = "oldest"


_DESCRIPTIONS = {
    "instances_topic": "Instance3DArray to complete",
    "source_cloud_topic": "the segmented PointCloud2, for instances without points (empty: not subscribed)",
    "weights": "SnowflakeNet weights file (empty: the committed weights)",
    "sp_threshold": "rocks with a shape percentage below this are reported but left out of the statistics",
    "min_instance_score": "rocks segmented with a lower Instance3D.score are reported but left out of the statistics",
    "sp_directions": "directions of the shape-percentage sphere (seed: 1,000)",
    "specific_gravity": "Gs: mass = volume * Gs * 1000 kg/m^3",
    "min_points": "instances with fewer observed points are not completed (diagnosed)",
    "volume_correction": f"systematic-underestimation correction: {', '.join(VOLUME_CORRECTIONS)} or a factor; "
                         "reported beside the raw values",
    "clean_partial": "drop stray points of each instance (statistical outliers) before completing it",
    "partial_std_ratio": "a point is a stray one beyond this many sigmas of the mean distance to its 20 neighbours",
    "smooth_partial_neighbours": "each rock's points moved onto the plane of this many neighbours before completion "
                                 "(depth noise; the graphs: UAV 40, LiDAR 10; 0: off)",
    "completion_views": "turns about the vertical each accepted rock is completed from, united (1: one pass)",
    "hull_with_observed": "measure each rock's hull over its completed and its observed points (else completed only)",
    "completed_std_ratio": "a completed point is a stray one beyond this many sigmas (dropped before the hull)",
    "sample_id": "sample name in the gradation reports (empty: the instances' frame)",
    "max_points_per_rock": "larger instances are thinned (farthest points) before the shape percentage",
    "queue_depth": "instance arrays waiting to be completed; beyond it one is dropped (counted, diagnosed)",
    "drop_policy": "which array a full queue drops: oldest or newest",
}

_CLOUD_CACHE = 4       # source clouds kept for instances without points


class ShapeCompletionNode(Node):
    def __init__(self) -> None:
        super().__init__("shape_completion")
        p = declare_dataclass_parameters(self, ShapeCompletionParameters, _DESCRIPTIONS)
        try:
            self.config = StockpileConfig(sp_threshold=p.sp_threshold, min_instance_score=p.min_instance_score,
                                          sp_directions=p.sp_directions,
                                          specific_gravity=p.specific_gravity, min_points=p.min_points,
                                          volume_correction=p.volume_correction, clean_partial=p.clean_partial,
                                          partial_std_ratio=p.partial_std_ratio,
                                          smooth_partial_neighbours=p.smooth_partial_neighbours,
                                          completion_views=p.completion_views,
                                          hull_with_observed=p.hull_with_observed,
                                          completed_std_ratio=p.completed_std_ratio)
        except ValueError as error:
            raise UsageError(f"parameters: {error}") from None
        if p.sp_directions < 10 or p.min_points < 10 or p.max_points_per_rock < p.min_points:
            raise UsageError("parameters sp_directions and min_points must be >= 10, max_points_per_rock >= min_points")
        self.parameters = p
        self.completer = ShapeCompleter(p.weights or None)
        self.clouds: OrderedDict[int, np.ndarray] = OrderedDict()
        self.diagnostics = NodeDiagnostics(self)
        self.worker = BoundedWorker("shape_completion_worker", self._complete, self.diagnostics, depth=p.queue_depth,
                                    policy=p.drop_policy, what="instance array",
                                    why_slow="completion is slower than the segmented clouds arrive")
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.completed_publisher = self.create_publisher(CompletedShapeArray, "completed", RESULT_QOS)
        self.cloud_publisher = self.create_publisher(PointCloud2, "completed_cloud", RESULT_QOS)
        self.gradation_publisher = self.create_publisher(GradationReport, "gradation", RESULT_QOS)
        # inputs last: whoever sees our subscriptions finds the outputs announced
        if p.source_cloud_topic:
            self.create_subscription(PointCloud2, p.source_cloud_topic, self.on_cloud, reliable)
        self.create_subscription(Instance3DArray, p.instances_topic, self.on_instances, reliable)
        self.get_logger().info(f"completing {p.instances_topic}: {self.completer.output_points} points per rock and "
                               f"view ({p.completion_views} views for accepted rocks), "
                               f"SP >= {p.sp_threshold:g}, Gs {p.specific_gravity:g}, volume correction "
                               f"{p.volume_correction}")

    def on_cloud(self, message: PointCloud2) -> None:
        stamp = stamp_to_ns(message.header.stamp)
        try:
            self.clouds[stamp] = pointcloud2_to_xyz(message, skip_nans=False).astype(np.float64)
        except ConversionError as error:
            self.diagnostics.diagnose("source_cloud", f"source cloud at {stamp} ns refused: {error}", stamp_ns=stamp)
            return
        while len(self.clouds) > _CLOUD_CACHE:
            self.clouds.popitem(last=False)

    def on_instances(self, message: Instance3DArray) -> None:
        self.diagnostics.count("received")
        stamp = stamp_to_ns(message.header.stamp)
        source = self.clouds.get(stamp)
        instances, problems, scores = [], [], {}
        for instance in message.instances:
            scores[int(instance.id)] = float(instance.score)
            try:
                points = self._instance_points(instance, source)
            except ConversionError as error:
                problems.append((int(instance.id), str(error)))
                continue
            instances.append((int(instance.id), points))
        self.worker.submit(WorkItem((instances, scores, problems, message.header, len(message.instances)), stamp))

    def _instance_points(self, instance, source: np.ndarray | None) -> np.ndarray:
        if instance.points.width * instance.points.height > 0:
            points = pointcloud2_to_xyz(instance.points, skip_nans=True).astype(np.float64)
        elif len(instance.point_indices):
            if source is None:
                raise ConversionError("no points and no source cloud with its stamp (set source_cloud_topic)")
            index = np.asarray(instance.point_indices, np.int64)
            if index.max() >= len(source):
                raise ConversionError(f"point index {int(index.max())} beyond the source cloud's {len(source)} points")
            points = source[index]
        else:
            raise ConversionError("no points and no point indices")
        if len(points) > self.parameters.max_points_per_rock:
            from agg_core.pointsampling import farthest_point_indices

            points = points[farthest_point_indices(points, self.parameters.max_points_per_rock)]
        return points

    def destroy_node(self) -> None:
        self.worker.stop()
        super().destroy_node()

    def _complete(self, item: WorkItem) -> None:
        instances, scores, problems, header, received = item.payload
        analysis = analyse_instances(instances, self.completer, self.config, scores=scores)
        for report in analysis.gradations.values():
            report.rejected += len(problems)          # instances whose points could not be read count as left out
        self.diagnostics.count("answered")
        for instance_id, reason in problems:
            self.diagnostics.diagnose("instance", f"instances at {item.stamp_ns} ns, rock {instance_id}: {reason}",
                                      inputs=0, stamp_ns=item.stamp_ns)
        for rock in analysis.rocks:
            if rock.diagnostic:
                self.diagnostics.diagnose("instance", f"instances at {item.stamp_ns} ns, rock {rock.instance_id}: "
                                          f"{rock.diagnostic}", inputs=0, stamp_ns=item.stamp_ns)
        self.completed_publisher.publish(self._shapes_message(analysis, problems, header, received))
        self.cloud_publisher.publish(self._cloud_message(analysis, header))
        sample = self.parameters.sample_id or header.frame_id
        for name, report in analysis.gradations.items():
            self.gradation_publisher.publish(gradation_to_msg(report, [analysis.summaries[name]], sample_id=sample,
                                                              header=header))
        self.get_logger().info(f"instances at {item.stamp_ns} ns: {received} rocks, {analysis.completed_count} "
                               f"completed, {len(analysis.accepted)} accepted (SP >= {self.config.sp_threshold:g}, "
                               f"score >= {self.config.min_instance_score:g})")

    def _shapes_message(self, analysis: StockpileAnalysis, problems, header, received: int) -> CompletedShapeArray:
        name, factor, detail = analysis.correction
        density = self.config.density_kg_m3
        message = CompletedShapeArray(header=header, instance_count=received, completed_count=analysis.completed_count,
                                      accepted_count=len(analysis.accepted),
                                      shape_percentage_threshold=float(self.config.sp_threshold))
        for rock in analysis.rocks:
            completed = rock.completed if rock.morphology is not None else np.zeros((0, 3))
            message.shapes.append(CompletedShape(
                header=header, id=rock.instance_id, partial=xyz_to_pointcloud2(rock.partial.astype(np.float32), header),
                completed=xyz_to_pointcloud2(completed.astype(np.float32), header),
                shape_percentage=float(rock.shape_percentage), instance_score=float(rock.instance_score),
                accepted=rock.accepted, diagnostic=rock.diagnostic,
                morphology=morphology3d_to_msg(rock.morphology), density_kg_m3=density,
                estimated_mass_kg=float(rock.mass_kg),
                volume_correction=VolumeCorrection(name=name, factor=float(factor), detail=detail),
                corrected_volume_m3=float(rock.corrected_volume_m3), corrected_mass_kg=float(rock.corrected_mass_kg)))
        for instance_id, reason in problems:
            message.shapes.append(CompletedShape(header=header, id=instance_id, shape_percentage=float("nan"),
                                                 diagnostic=reason, morphology=morphology3d_to_msg(None),
                                                 density_kg_m3=density, estimated_mass_kg=float("nan"),
                                                 volume_correction=VolumeCorrection(name=name, factor=float(factor),
                                                                                    detail=detail),
                                                 corrected_volume_m3=float("nan"), corrected_mass_kg=float("nan")))
        return message

    @staticmethod
    def _cloud_message(analysis: StockpileAnalysis, header) -> PointCloud2:
        rocks = [r for r in analysis.rocks if r.morphology is not None]
        if not rocks:
            return xyz_to_pointcloud2(np.zeros((0, 3), np.float32), header, instance_id=np.zeros(0, np.uint32),
                                      accepted=np.zeros(0, np.uint8))
        xyz = np.concatenate([r.completed for r in rocks]).astype(np.float32)
        ids = np.concatenate([np.full(len(r.completed), r.instance_id, np.uint32) for r in rocks])
        accepted = np.concatenate([np.full(len(r.completed), r.accepted, np.uint8) for r in rocks])
        return xyz_to_pointcloud2(xyz, header, instance_id=ids, accepted=accepted)


def main(args=None) -> int:
    return run_node(ShapeCompletionNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
