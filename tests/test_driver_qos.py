"""Sensor inputs match real drivers: most camera and LiDAR drivers publish best effort (the
sensor-data QoS), which a reliable subscription never matches. The nodes' default
(sensor_qos auto) answers them; a subscription fixed to reliable says on /diagnostics why
nothing arrives and what to set."""

from __future__ import annotations

import re
from pathlib import Path

from agg_tools.bag import BagReader, BagWriter
from agg_tools.bag.qos import RELIABLE_VOLATILE
from agg_tools.testing import read_bag_messages

REPO = Path(__file__).resolve().parents[1]
BEST_EFFORT = {**RELIABLE_VOLATILE, "reliability": "best_effort", "depth": 5}


def _best_effort_copy(source: Path, path: Path, topics: list[str]) -> Path:
    """The messages of `topics` of `source`, offered best effort as a driver would."""
    reader = BagReader(source)
    with BagWriter(path) as writer:
        for topic in topics:
            info = reader.topics[topic]
            writer.add_topic(topic, info.type, info.message_definition, [BEST_EFFORT], info.type_description_hash)
        for message in reader.messages(topics):
            writer.write(message.topic, message.log_time_ns, message.data, message.publish_time_ns)
    return path


def _node(name: str, package: str, namespace: str, parameters: dict) -> dict:
    return {"nodes": [{"name": name, "package": package, "executable": name, "namespace": namespace,
                       "parameters": parameters}]}


def test_a_best_effort_camera_is_answered_with_default_parameters(harness, tmp_path):
    bag = _best_effort_copy(REPO / "bags" / "sim_stockpile_photos", tmp_path / "camera",
                            ["/camera/image_raw", "/camera/camera_info"])
    recorded = harness.replay(bag, ["/stockpile/instances", "/diagnostics"],
                              graph=_node("stockpile_2d", "agg_segment2d", "stockpile", {"camera": "/camera"}),
                              ready_line="stockpile photos on", play_args=["--rate", "0.5"], settle_s=120.0,
                              answered=(re.compile(r"image at \d+ ns: \d+ rocks, scale "), 6))
    assert recorded.count("/stockpile/instances") == 6
    notes = [s.message for s in recorded.statuses() if not s.name.endswith(": counters")]
    assert any("offers best effort: subscribed best effort" in m for m in notes), notes


def test_a_best_effort_lidar_is_answered_with_default_parameters(harness, tmp_path):
    merged = "/lidar/merged/points"
    bag = _best_effort_copy(REPO / "bags" / "sim_lidar_stockpile", tmp_path / "lidar", [merged])
    clouds = len(read_bag_messages(bag).of(merged))
    recorded = harness.replay(bag, ["/seg3d/instances"],
                              graph=_node("stockpile_seg3d", "agg_seg3d", "seg3d", {"cloud_topic": merged}),
                              ready_line="stockpile clouds on", settle_s=120.0,
                              answered=(re.compile(r"cloud at \d+ ns: \d+ points, \d+ rocks"), clouds))
    assert recorded.count("/seg3d/instances") == clouds >= 1
    assert all(len(array.instances) > 0 for array in recorded.of("/seg3d/instances"))


def test_a_subscription_fixed_to_reliable_names_the_incompatible_driver_and_the_remedy(harness, tmp_path):
    merged = "/lidar/merged/points"
    bag = _best_effort_copy(REPO / "bags" / "sim_lidar_stockpile", tmp_path / "lidar", [merged])
    launch = harness.launch(_node("stockpile_seg3d", "agg_seg3d", "seg3d",
                                  {"cloud_topic": merged, "sensor_qos": "reliable"}))
    try:
        launch.wait_for_line("stockpile clouds on", 120)
        recorder, output = harness.start_recorder(["/diagnostics"])
        code, text = harness.play(bag, "--wait-for-subscribers", "4")
        launch.wait_for_line("cannot match", 30)
        recorded = harness.stop_recorder(recorder, output)
    finally:
        launch.interrupt()
    notes = [s.message for s in recorded.statuses() if not s.name.endswith(": counters")]
    assert any("cannot match" in m and "RELIABILITY" in m and "sensor_qos" in m for m in notes), notes
    assert "cloud at" not in launch.output                     # nothing arrived
