"""`agg sim`: datasets from one command each, deterministic, and the bundled bags replay."""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from agg_core.errors import ExitCode
from agg_tools.bag import BagReader
from pycocotools import mask as coco_mask

REPO = Path(__file__).resolve().parents[1]


def _digest(folder: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            h.update(path.name.encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def test_library_is_deterministic_and_summarised(harness, tmp_path):
    for name in ("a", "b"):
        code, output = harness.run_agg("sim", "library", "--out", str(tmp_path / name), "--rr3", "2", "--rr4", "1",
                                       "--rr5", "0", "--quiet")
        assert code == 0, output
    assert _digest(tmp_path / "a") == _digest(tmp_path / "b")
    assert "RR3" in output and "1.55/1.97/3.26" in output      # the seed's row beside ours
    library = json.loads((tmp_path / "a" / "library.json").read_text())
    assert len(library["particles"]) == 3
    assert (tmp_path / "a" / "RR3_0000.ply").is_file() and list((tmp_path / "a").glob("RR3_0000_lod*.ply"))
    # `agg sim` capped numpy's loops at AVX2 (the same bytes on AVX2 and AVX-512 machines) and says so
    platform = json.loads((tmp_path / "a" / "dataset.json").read_text())["platform"]
    assert platform["numpy_simd_at_most_avx2"] is True and platform["numpy"] == np.__version__
    assert "not capped" not in output


def test_pile_scenes(harness, tmp_path):
    code, output = harness.run_agg("sim", "piles", "--out", str(tmp_path), "--count", "1", "--rocks", "27", "--quiet")
    assert code == 0, output
    scan = np.load(tmp_path / "scene_0000.npz")
    truth = json.loads((tmp_path / "scene_0000.json").read_text())
    assert set(scan.files) >= {"xyz", "rgb", "lidar_id", "instance_id"}
    ids = {entry["instance_id"] for entry in truth["instances"]}
    assert set(np.unique(scan["instance_id"])) - {0} <= ids
    assert sum(entry["visible_points"] for entry in truth["instances"]) == int((scan["instance_id"] > 0).sum())


def test_coco_images_with_rle_masks(harness, tmp_path):
    code, output = harness.run_agg("sim", "images", "--out", str(tmp_path), "--scenes", "1", "--rocks", "27",
                                   "--width", "320", "--height", "240", "--quiet")
    assert code == 0, output
    coco = json.loads((tmp_path / "annotations.json").read_text())
    assert len(coco["images"]) == 8 + 12 + 8                   # ring, UAV orbit at two heights, hand-held walk
    first = coco["images"][0]
    instances = cv2.imread(str(tmp_path / "instances" / Path(first["file_name"]).name), cv2.IMREAD_UNCHANGED)
    annotations = [a for a in coco["annotations"] if a["image_id"] == first["id"]]
    assert any(a["category_id"] == 2 for a in coco["annotations"])   # the calibration ball is labelled
    for annotation in annotations:
        decoded = coco_mask.decode(annotation["segmentation"])
        assert decoded.sum() == annotation["area"]
        np.testing.assert_array_equal(decoded.astype(bool), instances == annotation["instance_id"])


def test_conveyor_and_pairs(harness, tmp_path):
    code, output = harness.run_agg("sim", "conveyor", "--out", str(tmp_path / "conveyor"), "--rocks", "1", "--quiet")
    assert code == 0, output
    records = json.loads((tmp_path / "conveyor" / "conveyor.json").read_text())
    assert len(records) == 1 and [t["kind"] for t in records[0]["triplets"]] == ["calibration", "rock", "rock", "rock"]
    assert [v["camera"] for v in records[0]["triplets"][0]["views"]] == ["top", "front", "side"]
    assert {t["light"] for t in records[0]["triplets"]} <= {"sun", "shade"}
    code, output = harness.run_agg("sim", "pairs", "--out", str(tmp_path / "pairs"), "--shapes", "3",
                                   "--orientations", "2", "--quiet")
    assert code == 0, output
    split = json.loads((tmp_path / "pairs" / "split.json").read_text())
    assert len(split["test"]["shapes"]) == 1
    sample = np.load(next((tmp_path / "pairs").glob("*_v03.npz")))
    assert sample["partial"].shape == (2048, 3) and sample["complete"].shape == (16384, 3)


@pytest.mark.parametrize("name,topic,count", [
    ("sim_conveyor", "/conveyor/side/image_raw", 8),
    ("sim_stockpile_photos", "/camera/image_raw", 6),
    ("sim_uav_orbit", "/uav/camera/image_raw/compressed", 24),
    ("sim_lidar_stockpile", "/lidar/merged/points", 1),
])
def test_bundled_bags_replay_with_their_ground_truth(harness, name, topic, count):
    bag = REPO / "bags" / name
    assert (bag / "ground_truth.json").is_file()
    assert sum(p.stat().st_size for p in bag.iterdir()) < 10 * 1024 * 1024     # small enough for the repository
    recorded = harness.replay(bag, [topic], play_args=["--topics", topic, "--rate", "20"])
    assert recorded.count(topic) == count == BagReader(bag).topics[topic].message_count


def test_sim_rig_node_publishes_like_a_lidar(harness):
    graph = {"nodes": [{"name": "rig", "package": "agg_capture", "executable": "sim_rig",
                        "parameters": {"rig": "lidar", "seed": 3, "rate_hz": 5.0, "loop": True}}]}
    launch = harness.launch(graph)
    try:
        launch.wait_for_line("publishing", 120)
        recorder, output = harness.start_recorder(["/lidar/merged/points", "/lidar/l00/points", "/tf_static",
                                                   "/ground_truth"])
        time.sleep(1.0)  # a few frames at 5 Hz
        recorded = harness.stop_recorder(recorder, output)
    finally:
        launch.interrupt()
    assert recorded.count("/lidar/merged/points") >= 1
    # as a real rig: each scanner in its own frame, the scanners' poses latched on /tf_static
    assert recorded.of("/lidar/l00/points")[0].header.frame_id == "lidar_00"
    assert sorted(t.child_frame_id for t in recorded.of("/tf_static")[0].transforms) == [f"lidar_{i:02d}" for i in range(15)]
    truth = json.loads(recorded.of("/ground_truth")[0].data)
    assert truth["rig"] == "lidar" and len(truth["lidar_positions_m"]) == 15


def test_bad_sim_arguments(harness, tmp_path):
    code, output = harness.run_agg("sim", "library", "--out", str(tmp_path), "--rr3", "0", "--rr4", "0", "--rr5", "0")
    assert code == ExitCode.USAGE and "no rocks requested" in output


def test_rig_recordings_are_identical_from_the_same_seed():
    """What `agg sim bags` writes regenerates identically (CDR padding aside: compare content)."""
    import numpy as np
    from agg_capture.ros.sim_messages import rig_recording
    from agg_core.jsonio import dumps_json
    from agg_ros.convert import pointcloud2_to_structured

    a, b = rig_recording("lidar", 5), rig_recording("lidar", 5)
    assert dumps_json(a.truth) == dumps_json(b.truth)
    assert [(t, s) for t, s, _ in a.messages] == [(t, s) for t, s, _ in b.messages]
    for (topic, _, x), (_, _, y) in zip(a.messages, b.messages):
        if topic == "/tf_static":             # the scanners' poses
            assert x == y and len(x.transforms) == 15
        else:
            np.testing.assert_array_equal(pointcloud2_to_structured(x), pointcloud2_to_structured(y))


def test_sim_rig_with_a_bad_parameter_says_so(harness):
    graph = {"nodes": [{"name": "rig", "package": "agg_capture", "executable": "sim_rig",
                        "parameters": {"rig": "submarine"}}]}
    launch = harness.launch(graph)
    assert launch.wait(60) == ExitCode.NODE_DIED
    assert "parameter rig='submarine': choose one of conveyor, stockpile, uav, lidar" in launch.output
    assert "Traceback" not in launch.output
