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
from agg_core.specs import find_spec
from agg_ros.agg_convert import (
    completed_cloud_to_msg,
    completed_shapes_to_msg,
    gradation_to_msg,
    instances3d_from_msg,
)
from agg_ros.convert import ConversionError, pointcloud2_to_xyz, stamp_to_ns
from agg_ros.diagnostics import NodeDiagnostics
from agg_ros.node import GuardedNode, run_node
from agg_ros.params import declare_dataclass_parameters
from agg_ros.qos import RESULT_QOS
from agg_ros.worker import BoundedWorker, WorkItem
from sensor_msgs.msg import PointCloud2

from agg_complete.core.completion import ShapeCompleter
from agg_complete.core.stockpile import VOLUME_CORRECTIONS, StockpileConfig, analyse_instances, spec_verdict
from agg_msgs.msg import CompletedShapeArray, GradationReport, Instance3DArray


@dataclass(frozen=True)
class ShapeCompletionParameters(StockpileConfig):
    """The analysis' settings (agg_complete.core.stockpile.StockpileConfig: its defaults are
    what the evaluation measured, validated there) and the node's own: topics, weights, queue."""
    instances_topic: str = "instances"
    source_cloud_topic: str = ""
    weights: str = ""
    sample_id: str = ""
    spec: str = ""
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
    "spec": "a specification class (e.g. FP14-3, or FILE.yaml:CLASS) every gradation report carries the verdict "
            "against (empty: none)",
    "max_points_per_rock": "larger instances are thinned (farthest points) before the shape percentage",
    "queue_depth": "instance arrays waiting to be completed; beyond it one is dropped (counted, diagnosed)",
    "drop_policy": "which array a full queue drops: oldest or newest",
}

_CLOUD_CACHE = 4       # source clouds kept for instances without points


class ShapeCompletionNode(GuardedNode):
    def __init__(self) -> None:
        super().__init__("shape_completion")
        try:
            p = declare_dataclass_parameters(self, ShapeCompletionParameters, _DESCRIPTIONS)
        except ValueError as error:
            raise UsageError(f"parameters: {error}") from None
        self.parameters = p
        self.spec = find_spec(p.spec)[0] if p.spec else None
        self.completer = ShapeCompleter(p.weights or None)
        self.clouds: OrderedDict[int, np.ndarray] = OrderedDict()
        self.diagnostics = NodeDiagnostics(self)
        self.worker = BoundedWorker("shape_completion_worker", self._complete, self.diagnostics, depth=p.queue_depth,
                                    policy=p.drop_policy, what="instance array",
                                    why_slow="completion is slower than the segmented clouds arrive")
        self.completed_publisher = self.create_publisher(CompletedShapeArray, "completed", RESULT_QOS)
        self.cloud_publisher = self.create_publisher(PointCloud2, "completed_cloud", RESULT_QOS)
        self.gradation_publisher = self.create_publisher(GradationReport, "gradation", RESULT_QOS)
        # inputs last: whoever sees our subscriptions finds the outputs announced
        if p.source_cloud_topic:
            self.create_subscription(PointCloud2, p.source_cloud_topic, self.on_cloud, RESULT_QOS)
        self.create_subscription(Instance3DArray, p.instances_topic, self.on_instances, RESULT_QOS)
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
        instances, unreadable, scores = instances3d_from_msg(message, self.clouds.get(stamp))
        self.worker.submit(WorkItem((instances, unreadable, scores, message.header, len(message.instances)), stamp))

    def destroy_node(self) -> None:
        self.worker.stop()
        super().destroy_node()

    def _complete(self, item: WorkItem) -> None:
        instances, unreadable, scores, header, received = item.payload
        analysis = analyse_instances(instances, self.completer, self.parameters, scores=scores, unreadable=unreadable)
        self.diagnostics.count("answered")
        for rock in analysis.rocks:
            if rock.diagnostic:
                self.diagnostics.diagnose("instance", f"instances at {item.stamp_ns} ns, rock {rock.instance_id}: "
                                          f"{rock.diagnostic}", inputs=0, stamp_ns=item.stamp_ns)
        self.completed_publisher.publish(completed_shapes_to_msg(analysis, header, instance_count=received))
        self.cloud_publisher.publish(completed_cloud_to_msg(analysis, header))
        sample = self.parameters.sample_id or header.frame_id
        verdict = spec_verdict(analysis, self.spec) if self.spec is not None else None
        if verdict is not None:
            self.get_logger().info(f"instances at {item.stamp_ns} ns against {self.spec.name}: {verdict.status} "
                                   f"({verdict.sample_size} rocks: " + ", ".join(
                                       f"D{p.point.percent:g} {p.status}" for p in verdict.points) + ")")
        for name, report in analysis.gradations.items():
            self.gradation_publisher.publish(gradation_to_msg(report, [analysis.summaries[name]], sample_id=sample,
                                                              header=header, verdict=verdict))
        self.get_logger().info(f"instances at {item.stamp_ns} ns: {received} rocks, {analysis.completed_count} "
                               f"completed, {len(analysis.accepted)} accepted (SP >= {self.parameters.sp_threshold:g}, "
                               f"score >= {self.parameters.min_instance_score:g})")


def main(args=None) -> int:
    return run_node(ShapeCompletionNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
