"""play -> record round trips over DDS: every message exactly once, in order, same content."""

from __future__ import annotations

import numpy as np
from agg_ros.convert import image_to_numpy, pointcloud2_to_xyz, stamp_to_ns
from agg_tools.testing import read_bag_messages
from agg_tools.testing.bags import write_cloud_bag, write_image_bag


def _assert_same_sequence(original, recorded, decode):
    assert len(recorded) == len(original), f"{len(recorded)} of {len(original)} messages arrived"
    original_stamps = [stamp_to_ns(m.header.stamp) for m in original]
    recorded_stamps = [stamp_to_ns(m.header.stamp) for m in recorded]
    assert recorded_stamps == original_stamps  # exactly once each, in order
    for sent, received in zip(original, recorded):
        assert received.header.frame_id == sent.header.frame_id
        np.testing.assert_array_equal(decode(received), decode(sent))


def test_images_round_trip(harness, tmp_path):
    bag = write_image_bag(tmp_path / "images", count=1000, width=640, height=480, rate_hz=200.0, seed=3)
    recorded = harness.replay(bag, ["/camera/image_raw"])
    original = read_bag_messages(bag).of("/camera/image_raw")
    received = recorded.of("/camera/image_raw")
    _assert_same_sequence(original, received, image_to_numpy)
    assert (received[0].height, received[0].width, received[0].encoding) == (480, 640, "rgb8")
    reader_info = recorded.path / "metadata.yaml"
    assert reader_info.is_file()


def test_clouds_round_trip(harness, tmp_path):
    bag = write_cloud_bag(tmp_path / "clouds", count=200, points=100_000, rate_hz=50.0, seed=4)
    recorded = harness.replay(bag, ["/lidar/points"])
    original = read_bag_messages(bag).of("/lidar/points")
    received = recorded.of("/lidar/points")
    _assert_same_sequence(original, received, lambda m: pointcloud2_to_xyz(m, skip_nans=False))
    assert received[0].width == 100_000 and [f.name for f in received[0].fields] == ["x", "y", "z"]


def test_recorded_bag_keeps_offered_qos_and_definitions(harness, tmp_path):
    from agg_tools.bag import BagReader

    bag = write_image_bag(tmp_path / "few", count=5, width=32, height=24, rate_hz=50.0)
    recorded = harness.replay(bag, ["/camera/image_raw"])
    info = BagReader(recorded.path).topics["/camera/image_raw"]
    assert info.type == "sensor_msgs/msg/Image"
    assert info.offered_qos_profiles and info.offered_qos_profiles[0]["reliability"] == "reliable"
    assert "MSG: std_msgs/Header" in info.message_definition
    assert info.type_description_hash.startswith("RIHS01_")
