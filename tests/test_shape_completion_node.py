"""The shape_completion node replayed: a bag of instance arrays cut from the bundled LiDAR
scan by its per-point truth (every rock completed and measured, the SP filter in the
gradation reports, the completed cloud for viewing) with bad rocks among them (too few
points, a line, indices without points: from the source cloud when it is there, a
diagnostic when not); and the whole LiDAR graph (segmentation -> completion) on the bag,
which is also where the stockpile_seg3d node's replay of the bundled scan is checked."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
from agg_core.instance_metrics import label_iou_matrix, score_instances
from agg_ros.convert import ns_to_stamp, pointcloud2_to_structured, pointcloud2_to_xyz, stamp_to_ns, xyz_to_pointcloud2
from agg_tools.bag import BagWriter, message_definition
from agg_tools.bag.qos import RELIABLE_VOLATILE
from agg_tools.testing import read_bag_messages

REPO = Path(__file__).resolve().parents[1]
LIDAR_BAG = REPO / "bags" / "sim_lidar_stockpile"
MERGED = "/lidar/merged/points"
# the PointGroup weights of the segmentation, as test_stockpile_seg3d_node takes them
POINTGROUP_WEIGHTS = {"weights": os.environ["AGG_TEST_POINTGROUP"]} if "AGG_TEST_POINTGROUP" in os.environ else {}
# the node's line per answered instance array (not a rock's diagnostic, which also names the array)
COMPLETION_ANSWER = re.compile(r"instances at \d+ ns: \d+ rocks, \d+ completed, \d+ accepted")
OUTPUTS = ["/complete/completed", "/complete/completed_cloud", "/complete/gradation", "/diagnostics"]


def _completion_node(**parameters) -> dict:
    return {"name": "shape_completion", "package": "agg_complete", "executable": "shape_completion",
            "namespace": "complete", "parameters": {"queue_depth": 8, **parameters}}


def _instances_bag(path: Path) -> tuple[Path, int]:
    from rclpy.serialization import serialize_message

    from agg_msgs.msg import Instance3D, Instance3DArray

    scan = read_bag_messages(LIDAR_BAG, [MERGED]).of(MERGED)[0]
    structured = pointcloud2_to_structured(scan)
    xyz = np.stack([structured[a] for a in "xyz"], 1).astype(np.float32)
    truth = structured["instance"].astype(np.int64)
    start = stamp_to_ns(scan.header.stamp)

    def array(stamp: int, instances: list[Instance3D]) -> Instance3DArray:
        header = type(scan.header)(stamp=ns_to_stamp(stamp), frame_id=scan.header.frame_id)
        for instance in instances:
            instance.header = header
        return Instance3DArray(header=header, source_point_count=len(xyz), instances=instances)

    rocks = [Instance3D(id=int(i), score=1.0, label="rock", point_indices=np.nonzero(truth == i)[0].tolist(),
                        points=xyz_to_pointcloud2(xyz[truth == i])) for i in np.unique(truth[truth > 0])]
    line = np.c_[np.linspace(0, 0.1, 60), np.zeros(60), np.zeros(60)].astype(np.float32)
    indices_only = np.nonzero(truth == truth[truth > 0][0])[0]
    first = rocks + [Instance3D(id=900, points=xyz_to_pointcloud2(xyz[:5])),
                     Instance3D(id=901, points=xyz_to_pointcloud2(line)),
                     Instance3D(id=902, point_indices=indices_only.tolist()),        # from the source cloud
                     Instance3D(id=903, point_indices=[len(xyz) + 10])]
    second = [Instance3D(id=904, point_indices=indices_only.tolist())]               # no cloud with its stamp
    with BagWriter(path) as writer:
        writer.add_topic(MERGED, "sensor_msgs/msg/PointCloud2", message_definition("sensor_msgs/msg/PointCloud2"),
                         [RELIABLE_VOLATILE])
        writer.add_topic("/seg3d/instances", "agg_msgs/msg/Instance3DArray",
                         message_definition("agg_msgs/msg/Instance3DArray"), [RELIABLE_VOLATILE])
        writer.write(MERGED, start, serialize_message(scan))
        writer.write("/seg3d/instances", start + 200_000_000, serialize_message(array(start, first)))
        writer.write("/seg3d/instances", start + 700_000_000, serialize_message(array(start + 1_000_000_000, second)))
    return path, len(rocks)


def test_instance_arrays_are_completed_reported_and_bad_rocks_diagnosed(harness, tmp_path):
    bag, rock_count = _instances_bag(tmp_path / "instances")
    graph = {"name": "shape_completion_test", "nodes": [_completion_node(
        instances_topic="/seg3d/instances", source_cloud_topic=MERGED, sample_id="test_pile")]}
    recorded = harness.replay(bag, OUTPUTS, graph=graph, ready_line="completing /seg3d/instances", settle_s=120.0,
                              answered=(COMPLETION_ANSWER, 2))
    arrays = recorded.of("/complete/completed")
    assert len(arrays) == 2
    first, second = arrays
    assert first.instance_count == rock_count + 4 and len(first.shapes) == rock_count + 4
    assert first.completed_count == rock_count + 1                   # every true rock and the one from the cloud
    assert 0 < first.accepted_count <= first.completed_count and first.shape_percentage_threshold == np.float32(0.75)
    shapes = {s.id: s for s in first.shapes}
    assert "too few points" in shapes[900].diagnostic and "line" in shapes[901].diagnostic
    assert not shapes[902].diagnostic and shapes[902].completed.width > 0
    assert not shapes[902].accepted and shapes[902].instance_score == 0.0      # unscored: completed, not counted
    assert "beyond the source cloud" in shapes[903].diagnostic
    assert "no source cloud" in second.shapes[0].diagnostic and second.completed_count == 0
    for shape in first.shapes:
        if shape.diagnostic:
            assert np.isnan(shape.morphology.volume_m3) and shape.completed.width == 0
            continue
        partial, completed = pointcloud2_to_xyz(shape.partial), pointcloud2_to_xyz(shape.completed)
        # accepted rocks are completed from 4 turns of their partial (united), the others from one
        assert len(completed) == (4 if shape.accepted else 1) * 2048 and len(partial) >= 30
        assert np.linalg.norm(completed.mean(axis=0) - partial.mean(axis=0)) < 0.1      # the rock where it was seen
        assert shape.accepted == (shape.shape_percentage >= 0.75 and shape.instance_score >= 0.9)
        assert 0.02 < shape.morphology.equivalent_spherical_diameter_m < 0.3                 # RR3-sized rocks
        assert abs(shape.estimated_mass_kg - 2650.0 * shape.morphology.volume_m3) < 1e-9
        assert shape.volume_correction.factor == 1.0 and shape.corrected_volume_m3 == shape.morphology.volume_m3
    reports = [r for r in recorded.of("/complete/gradation") if stamp_to_ns(r.header.stamp) == stamp_to_ns(first.header.stamp)]
    assert sorted(r.size_metric for r in reports) == ["equivalent_diameter_m", "flat_elongated_ratio", "mass_kg"]
    for report in reports:
        assert report.sample_id == "test_pile" and report.sample_size == first.accepted_count
        assert report.rejected_count == len(first.shapes) - first.accepted_count
        assert report.filters_applied[:2] == ["shape_percentage>=0.75", "instance_score>=0.9"]
        assert report.filters_applied[0] == "shape_percentage>=0.75" and abs(report.percent_passing[-1] - 100.0) < 1e-9
    cloud = pointcloud2_to_structured(recorded.of("/complete/completed_cloud")[0])
    assert cloud.dtype.names == ("x", "y", "z", "instance_id", "accepted")
    assert len(cloud) == 2048 * (first.completed_count + 3 * first.accepted_count)
    problems = "\n".join(s.message for s in recorded.statuses() if not s.name.endswith(": counters"))
    for rock in (900, 901, 903, 904):
        assert f"rock {rock}:" in problems, problems
    counters = recorded.counters()
    assert counters["received"] == counters["answered"] == 2


def test_the_lidar_graph_segments_completes_and_reports_the_bundled_scan(harness):
    """The bag through both nodes: the one replay of the bundled scan in the suite, so it
    checks the segmentation (against the bag's per-point truth, the labelled cloud, the
    node's counters) as well as the completion."""
    scan = read_bag_messages(LIDAR_BAG, [MERGED]).of(MERGED)[0]
    truth = pointcloud2_to_structured(scan)["instance"].astype(np.int64)
    graph = {"name": "lidar_stockpile_test", "nodes": [
        {"name": "stockpile_seg3d", "package": "agg_seg3d", "executable": "stockpile_seg3d", "namespace": "seg3d",
         "parameters": {"cloud_topic": MERGED, **POINTGROUP_WEIGHTS}},
        _completion_node(instances_topic="/seg3d/instances", spec="FP14-1")]}
    recorded = harness.replay(LIDAR_BAG, ["/seg3d/instances", "/seg3d/labelled_cloud", *OUTPUTS], graph=graph,
                              ready_line="completing /seg3d/instances", settle_s=180.0,
                              answered=(COMPLETION_ANSWER, 1))
    instances, completed = recorded.of("/seg3d/instances"), recorded.of("/complete/completed")
    assert len(instances) == 1 and len(completed) == 1

    # segmentation: every instance's points, scored against the bag's per-point truth
    array = instances[0]
    assert stamp_to_ns(array.header.stamp) == stamp_to_ns(scan.header.stamp)
    assert array.header.frame_id == scan.header.frame_id and array.source_point_count == scan.width
    predicted = np.zeros(len(truth), np.int64)
    for instance in array.instances:
        indices = np.asarray(instance.point_indices, np.int64)
        assert instance.points.width == len(indices) and instance.label == "rock" and 0 <= instance.score <= 1
        assert min(instance.bbox.size_m.x, instance.bbox.size_m.y, instance.bbox.size_m.z) >= 0
        predicted[indices] = instance.id
    scores = score_instances(label_iou_matrix(predicted, truth)[0])
    assert scores.completeness >= 0.6 and scores.precision >= 0.7, scores
    labelled = pointcloud2_to_structured(recorded.of("/seg3d/labelled_cloud")[0])
    assert labelled.dtype.names == ("x", "y", "z", "instance_id") and len(labelled) == scan.width
    assert set(np.unique(labelled["instance_id"])) == {0} | {i.id for i in array.instances}
    segmentation = recorded.counters(node="/seg3d/stockpile_seg3d")
    assert segmentation["received"] == segmentation["answered"] == 1 and segmentation["diagnosed"] == 0

    # completion of every instance, the filters and the reports
    assert completed[0].instance_count == len(array.instances) >= 15
    # the bag's 24 rocks: the SP and instance-score filters keep about a third (8 on this machine)
    assert 5 <= completed[0].accepted_count <= completed[0].completed_count
    accepted = [shape for shape in completed[0].shapes if shape.accepted]
    assert all(0.02 < shape.morphology.equivalent_spherical_diameter_m < 0.3 for shape in accepted)   # RR3-sized
    assert len(recorded.of("/complete/gradation")) == 3
    # the node's spec: every report carries the verdict on the accepted rocks, per control point
    for report in recorded.of("/complete/gradation"):
        assert report.spec == "FP14-1" and report.spec_measure == "intermediate_dimension"
        assert report.spec_verdict in ("pass", "fail", "undecided")
        assert list(report.spec_percents) == [15, 50, 85, 100] and len(report.spec_point_verdicts) == 4
        assert all(0 < lo <= hi for lo, hi in zip(report.spec_ci_low, report.spec_ci_high))
    completion = recorded.counters(node="/complete/shape_completion")
    assert completion["received"] == completion["answered"] == 1
