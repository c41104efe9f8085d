"""The three_view node replayed: the bundled conveyor bag, and a bag of bad triplets."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from agg_ros.convert import ns_to_stamp, stamp_to_ns
from agg_tools.bag import BagWriter, message_definition
from agg_tools.bag.qos import RELIABLE_VOLATILE
from agg_tools.testing import read_bag_messages

REPO = Path(__file__).resolve().parents[1]
CONVEYOR_BAG = REPO / "bags" / "sim_conveyor"
VIEWS = ("top", "front", "side")
OUTPUTS = ["/conveyor/particle_volume", "/conveyor/overlay", "/diagnostics"]
GRAPH = {"name": "three_view_test", "nodes": [{"name": "three_view", "package": "agg_recon3d", "executable": "three_view",
                                               "namespace": "conveyor", "parameters": {"timeout_s": 1.0}}]}


def test_conveyor_bag_replays_with_every_rock_measured(harness):
    truth = json.loads((CONVEYOR_BAG / "ground_truth.json").read_text())
    recorded = harness.replay(CONVEYOR_BAG, OUTPUTS, graph=GRAPH, ready_line="three-view rig on", settle_s=4.0)
    volumes = recorded.of("/conveyor/particle_volume")
    rocks = [t for t in truth["triplets"] if t["kind"] == "rock"]
    assert [stamp_to_ns(v.header.stamp) for v in volumes] == [t["stamp_ns"] for t in rocks]
    for volume, rock in zip(volumes, rocks):
        assert volume.estimated_mass_kg == pytest.approx(rock["mass_kg"], rel=0.15)
        assert volume.volume_m3 == pytest.approx(volume.raw_volume_m3 * volume.corrections[0].factor
                                                 * volume.corrections[1].factor, rel=1e-9)
        assert [c.name for c in volume.corrections] == ["systematic", "resolution"]
        assert list(volume.view_names) == list(VIEWS) and len(volume.view_morphology) == 3
        assert volume.calibration_source == "calibration_triplet"
        assert volume.cuboid_volume_m3 > volume.volume_m3
        assert volume.header.frame_id == "belt"
    assert recorded.count("/conveyor/overlay") == len(truth["triplets"])
    assert [s.message for s in recorded.statuses() if not s.name.endswith(": counters")] == []
    counters = recorded.counters()
    assert counters["received"] == 3 * len(truth["triplets"]) == counters["answered"]
    assert counters["diagnosed"] == counters["dropped"] == 0


def _bad_triplets_bag(path: Path) -> Path:
    """Bad triplets between good ones, from the conveyor bag's images (triplet k at stamp
    START + k * 0.5 s: 0 calibration, 1-3 rock orientations)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Image

    source = read_bag_messages(CONVEYOR_BAG)
    start = stamp_to_ns(source.of("/conveyor/top/image_raw")[0].header.stamp)

    def frames(k: int, view: str):
        index = k
        return source.of(f"/conveyor/{view}/image_raw")[index], source.of(f"/conveyor/{view}/camera_info")[index]

    plan = [  # (source triplet, what to break)
        (1, None),                     # a rock before any calibration
        (0, None),                     # the calibration ball
        (1, "mono top"),               # top in mono8: a colour rig cannot use it
        (2, "no front"),               # the front view never arrives
        (2, None),                     # good
        (3, "empty side"),             # zero-size side image
        (3, "zero focal top"),         # good images, a bad CameraInfo on top (ignored, diagnosed)
    ]
    topics = [f"/conveyor/{v}/{kind}" for v in VIEWS for kind in ("image_raw", "camera_info")]
    with BagWriter(path) as writer:
        for topic in topics:
            kind = "sensor_msgs/msg/Image" if topic.endswith("image_raw") else "sensor_msgs/msg/CameraInfo"
            writer.add_topic(topic, kind, message_definition(kind), [RELIABLE_VOLATILE])
        for number, (k, fault) in enumerate(plan):
            stamp = start + number * 500_000_000
            for view in VIEWS:
                image, info = frames(k, view)
                if fault == f"no {view}":
                    continue
                image.header.stamp = info.header.stamp = ns_to_stamp(stamp)
                if fault == f"mono {view}":
                    image = Image(header=image.header, height=image.height, width=image.width, encoding="mono8",
                                  step=image.width, data=bytes(image.width * image.height))
                if fault == f"empty {view}":
                    image = Image(header=image.header, height=0, width=0, encoding="rgb8", step=0, data=b"")
                if fault == f"zero focal {view}":
                    info.k = [0.0] * 9
                writer.write(f"/conveyor/{view}/camera_info", stamp, serialize_message(info))
                writer.write(f"/conveyor/{view}/image_raw", stamp, serialize_message(image))
    return path


def test_bad_triplets_are_diagnosed_and_the_next_good_one_is_measured(harness, tmp_path):
    bag = _bad_triplets_bag(tmp_path / "bad_triplets")
    recorded = harness.replay(bag, OUTPUTS, graph=GRAPH, ready_line="three-view rig on", settle_s=4.0)
    start = stamp_to_ns(read_bag_messages(bag).of("/conveyor/top/image_raw")[0].header.stamp)
    volumes = recorded.of("/conveyor/particle_volume")
    assert [(stamp_to_ns(v.header.stamp) - start) // 500_000_000 for v in volumes] == [4, 6]
    problems = [(s.name.rsplit(": ", 1)[-1], s.message) for s in recorded.statuses() if not s.name.endswith(": counters")]
    text = "\n".join(f"{name} {message}" for name, message in problems)
    assert any("no calibration ball" in m for _, m in problems), text
    assert any(n == "top/image_raw" and "mono8" in m for n, m in problems), text
    assert any(n == "top/image_raw" and "missing or too late" in m for n, m in problems), text
    assert any(n == "front/image_raw" and "front missing or too late" in m for n, m in problems), text
    assert any(n == "side/image_raw" and "zero size" in m for n, m in problems), text
    assert any(n == "top/camera_info" and "focal length" in m for n, m in problems), text
    counters = recorded.counters()
    # every image is answered or diagnosed: 7 triplets, one missing its front view
    images = 3 * 7 - 1
    assert counters["received"] == images
    assert counters["answered"] == 3 * 3                       # calibration and two rocks
    assert counters["answered"] + counters["diagnosed"] + counters["dropped"] == images
    assert all(m.volume_m3 > 0 for m in volumes)
