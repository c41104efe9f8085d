"""Frames as a rig has them: each scanner's cloud in its own frame, the scanners' poses on
/tf_static. The transform tree (agg_core.frames) on its own; the bundled LiDAR bag's
scanner clouds landing on its map cloud through its own /tf_static; cloud_merge and
stockpile_seg3d bringing sensor-frame clouds into map through /tf_static, and saying so
when a transform never comes."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from agg_core.frames import StampedTransform, TransformError, TransformTree, transform_points
from scipy.spatial.transform import Rotation

REPO = Path(__file__).resolve().parents[1]
LIDAR_BAG = REPO / "bags" / "sim_lidar_stockpile"
SCANNERS = [f"/lidar/l{i:02d}/points" for i in range(15)]


def _transform(parent, child, stamp, translation, yaw_deg=0.0):
    quaternion = Rotation.from_euler("z", yaw_deg, degrees=True).as_quat()
    return StampedTransform(parent, child, stamp, tuple(translation), tuple(quaternion))


def test_a_chain_of_static_transforms_and_the_inverse_way():
    tree = TransformTree()
    tree.set_transform(_transform("map", "base_link", 0, (1.0, 0.0, 0.0), 90), static=True)
    tree.set_transform(_transform("base_link", "lidar", 0, (0.0, 2.0, 0.5)), static=True)
    point = np.array([[1.0, 0.0, 0.0]])
    # lidar -> base_link: (1, 2, 0.5); base_link -> map: rotate 90 deg about z, then +x 1
    assert np.allclose(transform_points(tree.lookup("map", "lidar", 123), point), [[-1.0, 1.0, 0.5]])
    back = transform_points(tree.lookup("lidar", "map"), [[-1.0, 1.0, 0.5]])
    assert np.allclose(back, point)
    assert np.allclose(tree.lookup("lidar", "lidar"), np.eye(4))


def test_a_moving_frame_is_interpolated_and_never_extrapolated():
    tree = TransformTree()
    tree.set_transform(_transform("map", "uav", 1_000, (0.0, 0.0, 10.0), 0), static=False)
    tree.set_transform(_transform("map", "uav", 3_000, (2.0, 0.0, 10.0), 90), static=False)
    middle = tree.lookup("map", "uav", 2_000)
    assert np.allclose(middle[:3, 3], [1.0, 0.0, 10.0])
    assert Rotation.from_matrix(middle[:3, :3]).as_euler("xyz", degrees=True)[2] == pytest.approx(45.0)
    assert np.allclose(tree.lookup("map", "uav", 0)[:3, 3], [2.0, 0.0, 10.0])      # 0: the latest
    with pytest.raises(TransformError, match="extrapolation"):
        tree.lookup("map", "uav", 4_000)


def test_unknown_and_unconnected_frames_and_bad_transforms_are_named():
    tree = TransformTree()
    tree.set_transform(_transform("map", "lidar_00", 0, (0, 0, 1)), static=True)
    tree.set_transform(_transform("odom", "camera", 0, (0, 0, 1)), static=True)
    with pytest.raises(TransformError, match="'velodyne' is unknown .*lidar_00, map"):
        tree.lookup("map", "velodyne")
    with pytest.raises(TransformError, match="unconnected"):
        tree.lookup("map", "camera")
    with pytest.raises(ValueError, match="not a transform"):
        tree.set_transform(StampedTransform("map", "x", 0, (0, 0, 0), (0, 0, 0, 0)), static=True)
    with pytest.raises(ValueError, match="must be named and differ"):
        tree.set_transform(_transform("map", "map", 0, (0, 0, 0)), static=True)


def test_merge_keeps_common_fields_numbers_the_sensors_and_moves_the_points():
    from agg_core.cloudprep import merge_point_sets

    a = np.zeros(2, [("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "f4"), ("ring", "u2")])
    b = np.zeros(3, [("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "f4")])
    a["x"], b["intensity"] = 1.0, 7.0
    shift = np.eye(4)
    shift[:3, 3] = (0.0, 0.0, 2.0)
    merged = merge_point_sets([a, b], [None, shift])
    assert merged.dtype.names == ("x", "y", "z", "intensity", "sensor")
    assert merged["sensor"].tolist() == [0, 0, 1, 1, 1]
    assert merged["x"].tolist() == [1, 1, 0, 0, 0] and merged["z"].tolist() == [0, 0, 2, 2, 2]
    # with each point's scanner origin in the common frame (PCL's viewpoint fields)
    seen_from = merge_point_sets([a, b], [None, shift], viewpoints=True)
    assert seen_from.dtype.names == ("x", "y", "z", "intensity", "sensor", "vp_x", "vp_y", "vp_z")
    assert seen_from["vp_z"].tolist() == [0, 0, 2, 2, 2] and not seen_from["vp_x"].any()
    with pytest.raises(ValueError, match="x, y, z"):
        merge_point_sets([np.zeros(1, [("x", "f4")])], [None])


def _bag_transforms(bag: Path) -> TransformTree:
    from agg_ros.tf import message_to_transforms
    from agg_tools.testing import read_bag_messages

    tree = TransformTree()
    for message in read_bag_messages(bag, ["/tf_static"]).of("/tf_static"):
        for transform in message_to_transforms(message):
            tree.set_transform(transform, static=True)
    return tree


def test_the_bundled_scanner_clouds_land_on_the_map_cloud_through_the_bags_tf_static():
    """The bag is as a rig records it: 15 clouds in frames lidar_00..lidar_14, their poses
    on /tf_static; moved by those, each is exactly its part of the map-frame merged cloud
    (which carries the per-point truth)."""
    from agg_ros.convert import pointcloud2_to_structured, pointcloud2_to_xyz
    from agg_tools.testing import read_bag_messages

    tree = _bag_transforms(LIDAR_BAG)
    recorded = read_bag_messages(LIDAR_BAG, [*SCANNERS, "/lidar/merged/points"])
    merged = pointcloud2_to_structured(recorded.of("/lidar/merged/points")[0])
    for index, topic in enumerate(SCANNERS):
        cloud = recorded.of(topic)[0]
        assert cloud.header.frame_id == f"lidar_{index:02d}"
        in_map = transform_points(tree.lookup("map", cloud.header.frame_id), pointcloud2_to_xyz(cloud))
        part = merged[merged["lidar"] == index]
        assert np.abs(in_map - np.stack([part[a] for a in "xyz"], axis=1)).max() < 1e-5
        # in its own frame a scanner sees the pile ahead (x forward), not at the map's origin
        assert np.median(pointcloud2_to_xyz(cloud)[:, 0]) > 0.5


@pytest.mark.slow
def test_cloud_merge_brings_the_scanners_into_map_as_one_cloud(harness):
    from agg_ros.convert import pointcloud2_to_structured
    from agg_tools.testing import read_bag_messages

    graph = {"nodes": [{"name": "cloud_merge", "package": "agg_seg3d", "executable": "cloud_merge", "namespace": "lidar",
                        "parameters": {"input_topics": SCANNERS, "output_topic": "/lidar/map/points"}}]}
    recorded = harness.replay(LIDAR_BAG, ["/lidar/map/points", "/diagnostics"], graph=graph, ready_line="merging 15",
                              play_args=["--topics", "/tf_static", *SCANNERS], settle_s=60.0,
                              answered=(re.compile(r"scan at \d+ ns: 15 clouds"), 1))
    [cloud] = recorded.of("/lidar/map/points")
    assert cloud.header.frame_id == "map"
    merged = pointcloud2_to_structured(cloud)
    truth = pointcloud2_to_structured(read_bag_messages(LIDAR_BAG, ["/lidar/merged/points"]).of("/lidar/merged/points")[0])
    assert len(merged) == len(truth)
    assert np.abs(np.stack([merged[a] - truth[a] for a in "xyz"])).max() < 1e-5     # same points, same order
    assert (merged["sensor"] == truth["lidar"]).all() and (merged["instance"] == truth["instance"]).all()


@pytest.mark.slow
def test_a_scanner_cloud_in_its_own_frame_is_segmented_in_map_and_a_missing_transform_is_diagnosed(harness, tmp_path):
    """stockpile_seg3d with target_frame map: a cloud of frame lidar_00 with its static
    transform is segmented in map; a cloud of a frame nobody publishes is given up after
    transform_timeout_s with the reason, and the node answers the next cloud."""
    from agg_ros.convert import make_header, pointcloud2_to_xyz, stamp_to_ns
    from agg_tools.bag import BagReader, BagWriter
    from agg_tools.testing import read_bag_messages
    from rclpy.serialization import serialize_message

    source = read_bag_messages(LIDAR_BAG, ["/lidar/l00/points"]).of("/lidar/l00/points")[0]
    start = stamp_to_ns(source.header.stamp)
    reader = BagReader(LIDAR_BAG)
    bag = tmp_path / "frames"
    with BagWriter(bag) as writer:
        for topic in ("/tf_static", "/lidar/l00/points"):
            info = reader.topics[topic]
            writer.add_topic(topic, info.type, info.message_definition, info.offered_qos_profiles)
        writer.write("/tf_static", start, next(m.data for m in reader.messages(["/tf_static"])))
        for offset, frame in ((0, "lidar_00"), (1, "velodyne"), (2, "lidar_00")):
            source.header = make_header(frame, start + offset * 1_000_000_000)
            writer.write("/lidar/l00/points", start + offset * 1_000_000_000, serialize_message(source))
    graph = {"nodes": [{"name": "stockpile_seg3d", "package": "agg_seg3d", "executable": "stockpile_seg3d",
                        "namespace": "seg3d", "parameters": {"cloud_topic": "/lidar/l00/points", "target_frame": "map",
                                                             "transform_timeout_s": 1.0}}]}
    recorded = harness.replay(bag, ["/seg3d/labelled_cloud", "/diagnostics"], graph=graph,
                              ready_line="stockpile clouds on", settle_s=120.0,
                              answered=(re.compile(r"cloud at \d+ ns: \d+ points, \d+ rocks"), 2))
    labelled = recorded.of("/seg3d/labelled_cloud")
    assert [c.header.frame_id for c in labelled] == ["map", "map"]
    in_map = transform_points(_bag_transforms(LIDAR_BAG).lookup("map", "lidar_00"), pointcloud2_to_xyz(source))
    assert np.abs(pointcloud2_to_xyz(labelled[0]) - in_map).max() < 1e-5
    reasons = [s.message for s in recorded.statuses() if "given up" in s.message]
    assert any("'velodyne' is unknown" in m and "/tf_static" in m for m in reasons), reasons
