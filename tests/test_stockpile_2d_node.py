"""The stockpile_2d node replayed: the bundled stockpile-photo bag (every photo answered,
the ball found, gradations accumulated, the report written from the results), and a bag
of bad images between good ones."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from agg_ros.agg_convert import msg_to_mask
from agg_ros.convert import ns_to_stamp, stamp_to_ns
from agg_tools.bag import BagWriter, message_definition
from agg_tools.bag.qos import RELIABLE_VOLATILE
from agg_tools.testing import read_bag_messages
from agg_tools.testing.services import call_with_retry

REPO = Path(__file__).resolve().parents[1]
PHOTO_BAG = REPO / "bags" / "sim_stockpile_photos"
WEIGHTS = {"weights": __import__("os").environ["AGG_TEST_UNET"]} if "AGG_TEST_UNET" in __import__("os").environ else {}
# the node's line per answered photo (a diagnostic never says "rocks, scale")
PHOTO_ANSWER = re.compile(r"image at \d+ ns: \d+ rocks, scale ")
OUTPUTS = ["/stockpile/instances", "/stockpile/labels", "/stockpile/overlay", "/stockpile/gradation",
           "/stockpile/image_gradation", "/diagnostics"]


def _graph(**parameters):
    return {"name": "stockpile_2d_test", "nodes": [{
        "name": "stockpile_2d", "package": "agg_segment2d", "executable": "stockpile_2d", "namespace": "stockpile",
        "parameters": {"camera": "/camera", "queue_depth": 16, **WEIGHTS, **parameters}}]}


def test_photo_bag_replays_with_every_photo_answered_and_a_report(harness, tmp_path):
    images = read_bag_messages(PHOTO_BAG, ["/camera/image_raw"]).of("/camera/image_raw")
    recorded = harness.replay(PHOTO_BAG, OUTPUTS, graph=_graph(), ready_line="stockpile photos on", settle_s=120.0,
                              answered=(PHOTO_ANSWER, len(images)))
    arrays = recorded.of("/stockpile/instances")
    assert [stamp_to_ns(a.header.stamp) for a in arrays] == [stamp_to_ns(i.header.stamp) for i in images]
    assert recorded.count("/stockpile/labels") == recorded.count("/stockpile/overlay") == len(images)
    for array, labels in zip(arrays, recorded.of("/stockpile/labels")):
        assert labels.encoding == "mono16" and (labels.height, labels.width) == (array.image_height, array.image_width)
        rocks = [i for i in array.instances if i.label == "rock"]
        assert len(rocks) >= 10
        if array.scale_source == "ball":
            assert array.ball_diameter_px > 0 and array.scale_m_per_px > 0
            esd = np.array([r.morphology.equivalent_diameter_m for r in rocks])
            masses = np.array([r.estimated_mass_kg for r in rocks])
            # a sliver too thin for a Feret width is measured as NaN with a diagnostic, never as 0:
            # the real-photo default U-Net (2026-12-22) leaves one or two in a few of these photos
            assert np.all(masses[np.isfinite(masses)] > 0) and np.isfinite(masses).mean() >= 0.97
            assert np.all((esd[np.isfinite(esd)] > 0.005) & (esd[np.isfinite(esd)] < 1.0))   # riprap-sized, in metres
        else:
            assert array.scale_source == "none" and array.scale_m_per_px == 0
        mask = msg_to_mask(rocks[0].mask)
        assert mask.shape == (array.image_height, array.image_width) and mask.any()
    with_ball = [a for a in arrays if a.scale_source == "ball"]
    assert len(with_ball) >= len(arrays) // 2, [a.scale_source for a in arrays]
    runs = [g for g in recorded.of("/stockpile/gradation") if g.size_metric == "equivalent_diameter_m"]
    assert len(runs) == len(with_ball) and runs[-1].sample_size > runs[0].sample_size
    assert runs[-1].percent_passing[-1] == pytest.approx(100.0) and runs[-1].filters_applied == ["touches_border=false"]
    counters = recorded.counters()
    assert counters["received"] == len(images) == counters["answered"]
    assert counters["diagnosed"] == counters["dropped"] == 0
    # the report from the recorded results
    code, output = harness.run_agg("report", str(recorded.path), "--out", str(tmp_path / "report"),
                                   "--truth", str(PHOTO_BAG / "ground_truth.json"))
    assert code == 0, output
    page = (tmp_path / "report" / "index.html").read_text()
    assert "ESD (mm)" in page and "ground truth" in page
    assert (tmp_path / "report" / "run_equivalent_diameter_m.png").is_file()
    assert (tmp_path / "report" / "stockpile_overlay.png").is_file()


def _bad_images_bag(path: Path) -> Path:
    from agg_tools.testing.corpus import bad_camera_infos, bad_images, odd_images
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import CameraInfo, Image

    source = read_bag_messages(PHOTO_BAG, ["/camera/image_raw"]).of("/camera/image_raw")
    good = source[0]
    start = stamp_to_ns(good.header.stamp)

    def variant(kind: str, stamp: int) -> Image:
        header = type(good.header)(stamp=ns_to_stamp(stamp), frame_id=good.header.frame_id)
        w, h = good.width, good.height
        rgb = np.frombuffer(bytes(good.data), np.uint8).reshape(h, w, 3)
        if kind == "good":
            return Image(header=header, height=h, width=w, encoding="rgb8", step=w * 3, data=rgb.tobytes())
        if kind == "bgr8":
            return Image(header=header, height=h, width=w, encoding="bgr8", step=w * 3, data=rgb[..., ::-1].tobytes())
        if kind == "mono8":
            grey = rgb.mean(axis=2).astype(np.uint8)
            return Image(header=header, height=h, width=w, encoding="mono8", step=w, data=grey.tobytes())
        if kind == "16UC1":
            return Image(header=header, height=h, width=w, encoding="16UC1", step=w * 2, data=bytes(w * h * 2))
        if kind == "step":
            return Image(header=header, height=h, width=w, encoding="rgb8", step=w, data=rgb.tobytes())
        if kind == "empty":
            return Image(header=header, height=0, width=0, encoding="rgb8", step=0, data=b"")
        if kind == "huge":
            return Image(header=header, height=4000, width=4000, encoding="mono8", step=4000, data=bytes(16_000_000))
        if kind == "no ball":
            plain = np.full_like(rgb, 128)
            plain[100:200, 100:220] = (180, 170, 160)
            return Image(header=header, height=h, width=w, encoding="rgb8", step=w * 3, data=plain.tobytes())
        raise ValueError(kind)

    good_info = CameraInfo(header=good.header, width=good.width, height=good.height, distortion_model="plumb_bob",
                           d=[0.0] * 5, k=[600.0, 0, good.width / 2, 0, 600.0, good.height / 2, 0, 0, 1],
                           p=[600.0, 0, good.width / 2, 0, 0, 600.0, good.height / 2, 0, 0, 0, 1, 0])
    bad_infos = {name: info for name, info, _ in bad_camera_infos(good_info)}
    # each bad CameraInfo (of the images' size) is followed by a good image: refused, never applied
    plan = ["good", "16UC1", "step", "empty", "huge", "bgr8", "no ball", "mono8",
            "distortion_of_3", "distortion_of_100", "nan_distortion", "aspect", "too long", "duplicate", "earlier"]
    with BagWriter(path) as writer:
        writer.add_topic("/camera/image_raw", "sensor_msgs/msg/Image", message_definition("sensor_msgs/msg/Image"),
                         [RELIABLE_VOLATILE])
        writer.add_topic("/camera/camera_info", "sensor_msgs/msg/CameraInfo",
                         message_definition("sensor_msgs/msg/CameraInfo"), [RELIABLE_VOLATILE])
        stamp = start
        for number, kind in enumerate(plan):
            log_time = start + number * 500_000_000
            if kind == "duplicate":
                pass                                   # the previous image's stamp again
            elif kind == "earlier":
                stamp -= 200_000_000                   # out of order
            else:
                stamp = log_time
            if kind in bad_infos:
                writer.write("/camera/camera_info", log_time - 250_000_000, serialize_message(bad_infos[kind]))
                image = variant("good", stamp)
            elif kind == "aspect":
                image = next(m for name, m, _ in bad_images(variant("good", stamp)) if name == "extreme_aspect_ratio")
            elif kind == "too long":
                image = next(m for name, m, _ in odd_images(variant("good", stamp)) if name == "data_too_long")
            else:
                image = variant("good" if kind in ("duplicate", "earlier") else kind, stamp)
            writer.write("/camera/image_raw", log_time, serialize_message(image))
    return path


def test_bad_images_are_diagnosed_and_good_ones_answered(harness, tmp_path):
    bag = _bad_images_bag(tmp_path / "bad_images")
    recorded = harness.replay(bag, OUTPUTS, graph=_graph(max_image_pixels=4_000_000), ready_line="stockpile photos on",
                              settle_s=180.0, answered=(PHOTO_ANSWER, 10))  # the last photo of the bag is good
    start = stamp_to_ns(read_bag_messages(bag).of("/camera/image_raw")[0].header.stamp)
    arrays = recorded.of("/stockpile/instances")
    answered = [(stamp_to_ns(a.header.stamp) - start) // 500_000_000 for a in arrays]
    # good, bgr8, no ball, mono8; the good ones after each bad CameraInfo; the one with data
    # to spare, the duplicate of its stamp, the one stamped 0.2 s before it
    assert answered == [0, 5, 6, 7, 8, 9, 10, 12, 12, 11], answered
    problems = [s.message for s in recorded.statuses() if not s.name.endswith(": counters")]
    text = "\n".join(problems)
    assert any("16UC1" in m and "not supported" in m and "mono8" in m for m in problems), text
    assert any("step" in m for m in problems), text
    assert any("zero size" in m for m in problems), text
    assert any("exceeds the cap" in m for m in problems), text
    assert any("no calibration ball" in m and "no scale" in m for m in problems), text
    no_ball = arrays[2]
    assert no_ball.scale_source == "none" and no_ball.scale_m_per_px == 0
    assert all(np.isnan(i.morphology.equivalent_diameter_m) for i in no_ball.instances)
    assert sum("camera_info" in s.name and "ignored" in s.message for s in recorded.statuses()) == 3, text
    assert any("3 coefficients" in m for m in problems) and any("100 coefficients" in m for m in problems), text
    assert any("non-finite" in m for m in problems), text
    assert any("aspect ratio of 100000:1" in m for m in problems), text
    assert any("more than step*height" in m for m in problems), text
    assert any("repeats the previous one" in m for m in problems), text
    assert any("out of order" in m for m in problems), text
    counters = recorded.counters()
    assert counters["received"] == 15 and counters["answered"] == 10 and counters["diagnosed"] == 5, counters


def test_the_run_gradation_is_served_with_any_bins_and_a_new_sample_started_on_request(harness):
    import rclpy
    from std_srvs.srv import Trigger

    from agg_msgs.srv import GetGradation

    images = len(read_bag_messages(PHOTO_BAG, ["/camera/image_raw"]).of("/camera/image_raw"))
    launch = harness.launch(_graph(spec="FP14-3"))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(harness.env["ROS_DOMAIN_ID"]))
    try:
        launch.wait_for_line("stockpile photos on", 120)
        code, text = harness.play(PHOTO_BAG)
        assert code == 0, text
        launch.wait_for_line(PHOTO_ANSWER, 180, count=images)
        node = rclpy.create_node("asker", context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def call(service_type, name, **fields):
            answer = call_with_retry(node, executor, service_type, f"/stockpile/stockpile_2d/{name}",
                                     service_type.Request(**fields), timeout_s=60.0, attempt_s=10.0)
            assert answer is not None, launch.output
            return answer

        every = call(GetGradation, "get_gradation")
        assert every.success, every.message
        by_metric = {r.size_metric: r for r in every.reports}
        assert set(by_metric) == {"equivalent_diameter_m", "flat_elongated_ratio", "mass_kg"}
        esd = by_metric["equivalent_diameter_m"]
        assert esd.sample_id == "run" and esd.sample_size > 0 and esd.percent_passing[-1] == pytest.approx(100.0)
        # the node's spec: the verdict on the run's rocks (L min as the intermediate dimension)
        assert esd.spec == "FP14-3" and esd.spec_verdict in ("pass", "fail", "undecided")
        assert list(esd.spec_percents) == [15, 50, 85, 100] and len(esd.spec_point_verdicts) == 4
        edges = [0.0, 0.05, 0.1, 0.2, 1.0]                        # the user's own sieves, in m
        sieves = call(GetGradation, "get_gradation", metric="equivalent_diameter_m", bin_edges=edges)
        assert sieves.success and len(sieves.reports) == 1
        assert list(sieves.reports[0].bin_edges) == edges and sum(sieves.reports[0].counts) == esd.sample_size
        wrong = call(GetGradation, "get_gradation", metric="colour")
        assert not wrong.success and "choose" in wrong.message
        reset = call(Trigger, "reset")
        assert reset.success and "new sample run-2" in reset.message
        after = call(GetGradation, "get_gradation", metric="mass_kg")
        assert after.success and after.reports[0].sample_id == "run-2" and after.reports[0].sample_size == 0
        assert after.reports[0].spec_verdict == "undecided"               # no rocks yet in the new sample
        gone = call(GetGradation, "get_gradation", sample_id="run")
        assert not gone.success and "not kept" in gone.message
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        launch.interrupt()
