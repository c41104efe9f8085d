"""The multiview_reconstruction node replayed: the bundled UAV orbit reconstructed to a
metric cloud that meets the issue's targets against the bag's truth, and a stream of bad
images between good ones (diagnosed, the rest reconstructed)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from agg_core.truth import read_stored_surfaces
from agg_eval.recon import evaluate_metric_cloud
from agg_ros.convert import ns_to_stamp, pointcloud2_to_structured, rgb_to_compressed_image
from agg_tools.bag import BagWriter, message_definition
from agg_tools.bag.qos import RELIABLE_VOLATILE
from agg_tools.testing import read_bag_messages

REPO = Path(__file__).resolve().parents[1]
UAV_BAG = REPO / "bags" / "sim_uav_orbit"
IMAGES, INFO = "/uav/camera/image_raw/compressed", "/uav/camera/camera_info"
OUTPUTS = ["/recon/cloud", "/recon/camera_poses", "/recon/report", "/diagnostics"]


def _graph(**parameters):
    truth = json.loads((UAV_BAG / "ground_truth.json").read_text())
    return {"name": "multiview_test", "nodes": [{
        "name": "multiview_reconstruction", "package": "agg_recon3d", "executable": "multiview_reconstruction",
        "namespace": "recon", "parameters": {
            "camera": "/uav/camera", "compressed": True, "reconstruct_after_idle_s": 2.0,
            "blue_red_m": truth["markers"]["blue_red_m"], "blue_yellow_m": truth["markers"]["blue_yellow_m"],
            **parameters}}]}


def _replay_until(harness, bag: Path, graph: dict, done_line: str, timeout_s: float = 400.0):
    """Play the bag into the graph and record until the node logs `done_line`."""
    launch = harness.launch(graph)
    try:
        launch.wait_for_line("multi-view reconstruction of", 60.0)
        recorder, output = harness.start_recorder(OUTPUTS, wait_for_topics=False)
        for topic in OUTPUTS[:3]:
            recorder.wait_for_line(f"recording {topic} ", 60.0)
        code, text = harness.play(bag, timeout_s=120)
        assert code == 0, text
        launch.wait_for_line(done_line, timeout_s)
        time.sleep(2.0)                                   # the recorder receives the last messages
        return harness.stop_recorder(recorder, output)
    finally:
        launch.interrupt()


def test_the_uav_bag_replays_to_a_metric_cloud_meeting_the_targets(harness):
    recorded = _replay_until(harness, UAV_BAG, _graph(), "points in frame markers")
    report = recorded.of("/recon/report")[-1]
    assert report.ok and report.frame == "markers" and report.header.frame_id == "marker_ground", report.message
    assert report.images_received == 24 and report.registered >= 0.9 * 24
    assert report.scale_residual < 0.01
    cloud = pointcloud2_to_structured(recorded.of("/recon/cloud")[-1])
    assert cloud.dtype.names == ("x", "y", "z", "rgb") and len(cloud) == report.points > 100_000
    poses = recorded.of("/recon/camera_poses")[-1]
    assert len(poses.poses) == report.registered == len(report.registered_stamps_ns)
    truth = json.loads((UAV_BAG / "ground_truth.json").read_text())
    names = {image["stamp_ns"]: image["camera"] for image in truth["images"]}
    centres = {names[int(s)]: np.array([p.position.x, p.position.y, p.position.z])
               for s, p in zip(report.registered_stamps_ns, poses.poses)}
    xyz = np.stack([cloud[a] for a in "xyz"], axis=1).astype(float)
    result = evaluate_metric_cloud(xyz, centres, truth, read_stored_surfaces(UAV_BAG, truth).surface())
    assert abs(result["scale_error_pct"]) <= 1.0, result
    assert result["pile_error_median_mm"] <= 5.0, result
    counters = recorded.counters()
    assert counters["received"] == counters["answered"] == 24 and counters["diagnosed"] == 0


@pytest.mark.slow
def test_the_orbit_aligned_to_the_camera_poses_on_tf_lands_in_map(harness):
    """scale_reference poses: the UAV's camera pose on /tf at each image's stamp (as a drone's
    GNSS/INS publishes it; the bundled orbit carries them) gives the reconstruction its scale
    and places it in map, where the truth is, without markers."""
    recorded = _replay_until(harness, UAV_BAG, _graph(scale_reference="poses"), "points in frame poses")
    report = recorded.of("/recon/report")[-1]
    assert report.ok and report.frame == "poses" and report.header.frame_id == "map", report.message
    assert report.registered >= 0.9 * 24 and report.scale_residual < 0.01
    cloud = recorded.of("/recon/cloud")[-1]
    assert cloud.header.frame_id == "map"
    truth = json.loads((UAV_BAG / "ground_truth.json").read_text())
    points = pointcloud2_to_structured(cloud)
    xyz = np.stack([points[a] for a in "xyz"], axis=1).astype(float)
    result = evaluate_metric_cloud(xyz, {}, truth, read_stored_surfaces(UAV_BAG, truth).surface(), in_world=True)
    assert result["pile_error_median_mm"] <= 5.0, result


def _bad_images_bag(path: Path) -> Path:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import CompressedImage

    source = read_bag_messages(UAV_BAG, [IMAGES, INFO])
    images, infos = source.of(IMAGES), source.of(INFO)
    start = 1_700_000_000_000_000_000
    plan = []                                      # (topic, message)

    def header(stamp):
        return type(images[0].header)(stamp=ns_to_stamp(stamp), frame_id=images[0].header.frame_id)

    plan.append((IMAGES, images[0]))               # before any camera_info: held, not refused
    plan.append((INFO, infos[0]))
    plan.append((IMAGES, CompressedImage(header=header(start + 1), format="tiff", data=b"II*\x00")))
    plan.append((IMAGES, CompressedImage(header=header(start + 2), format="jpeg", data=b"not a jpeg at all")))
    plan.append((IMAGES, CompressedImage(header=header(start + 3), format="jpeg", data=b"")))
    small = np.full((120, 160, 3), 90, np.uint8)
    plan.append((IMAGES, rgb_to_compressed_image(small, header(start + 4))))     # not camera_info's size
    for image in images[1:10]:
        plan.append((IMAGES, image))
    plan.append((IMAGES, images[9]))               # the same stamp again
    with BagWriter(path) as writer:
        for topic, type_name in ((IMAGES, "sensor_msgs/msg/CompressedImage"), (INFO, "sensor_msgs/msg/CameraInfo")):
            writer.add_topic(topic, type_name, message_definition(type_name), [RELIABLE_VOLATILE])
        for number, (topic, message) in enumerate(plan):
            writer.write(topic, start + number * 100_000_000, serialize_message(message))
    return path


def test_bad_images_are_diagnosed_and_the_good_ones_reconstructed(harness, tmp_path):
    bag = _bad_images_bag(tmp_path / "bad_images")
    # a disparity search capped below what the orbit's pairs need: reconstructed, and noted
    recorded = _replay_until(harness, bag, _graph(scale_reference="none", dense_max_disparities=64),
                             "points in frame sfm_unscaled")
    report = recorded.of("/recon/report")[-1]
    assert report.ok and report.frame == "sfm_unscaled" and report.header.frame_id == "marker_ground_unscaled"
    assert report.images == 10 and report.registered >= 8, report.message
    assert np.isnan(report.scale_m_per_unit)
    problems = "\n".join(s.message for s in recorded.statuses() if not s.name.endswith(": counters"))
    assert "compressed format 'tiff' not supported" in problems
    assert "could not be decoded" in problems
    assert "has no data" in problems
    assert "160x120 but camera_info says 1024x768" in problems
    assert "duplicate stamp" in problems
    notes = [s.message for s in recorded.statuses() if s.name.endswith("dense stereo")]
    assert notes and "stereo pairs needed a wider disparity search than the matcher's cap" in notes[-1], notes
    assert int(notes[-1].split(" of ")[0]) > 0
    counters = recorded.counters()
    assert counters["received"] == 15 and counters["diagnosed"] == 5 and counters["answered"] == 10


@pytest.mark.parametrize(("parameters", "reason"), [
    ({"scale_reference": "tape measure"}, "parameter scale_reference='tape measure': choose markers, ball, poses, none"),
    ({"dense_min_consistent_views": 0}, "parameters: min_consistent_views=0: at least 1"),
    ({"sfm_threads": 0}, "parameters: threads=0: -1 (every core) or a positive count"),
    ({"dense_max_disparities": 100}, "parameters: max_disparities=100: a multiple of 16, at least 16"),
], ids=["scale_reference", "dense_min_consistent_views", "sfm_threads", "dense_max_disparities"])
def test_a_bad_parameter_stops_the_node_with_the_reason(harness, parameters, reason):
    from agg_core.errors import ExitCode

    graph = _graph(**parameters)
    launch = harness.launch(graph)
    assert launch.wait(60) == ExitCode.NODE_DIED
    assert reason in launch.output
    assert "Traceback" not in launch.output
