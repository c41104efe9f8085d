"""Reliability of the graph: faults (SIGKILL and restart, recorder killed, player resumed),
isolation by domain, input caps, and sustained load with counted drops."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from agg_ros.convert import stamp_to_ns
from agg_tools.bag import BagReader
from agg_tools.testing import read_bag_messages
from agg_tools.testing.bags import write_image_bag
from agg_tools.testing.replay import ReplayHarness, isolated_ros_environment

REPO = Path(__file__).resolve().parents[1]
CONVEYOR_BAG = REPO / "bags" / "sim_conveyor"


def _three_view(parameters: dict, **extra) -> dict:
    return {"name": "three_view", "package": "agg_recon3d", "executable": "three_view", "namespace": "conveyor",
            "parameters": parameters, **extra}


def test_node_killed_mid_replay_comes_back_with_its_calibration(harness, tmp_path):
    truth = json.loads((CONVEYOR_BAG / "ground_truth.json").read_text())["triplets"]
    calibration = tmp_path / "calibration.npz"
    graph = {"nodes": [_three_view({"calibration_file": str(calibration)}, restart="on-failure", max_restarts=3,
                                   restart_delay_s=0.2)]}
    launch = harness.launch(graph)
    try:
        pid = int(re.search(r"pid (\d+)", launch.wait_for_line("started three_view", 30)).group(1))
        launch.wait_for_line("three-view rig on", 60)
        recorder, output = harness.start_recorder(["/conveyor/particle_volume"])
        # 5 s between triplets: calibration, rock o0, o1, o2, calibration, rock ... The restarted
        # node must be up and subscribed before o2, 10 s after the kill; at 2.5 s between
        # triplets a slow restart (process start, imports, discovery) once missed it in make test
        player = harness.agg("play", str(CONVEYOR_BAG), "--rate", "0.1", "--wait-for-subscribers", "60", name="player")
        launch.wait_for_line("rock 1 at", 60)
        os.kill(pid, signal.SIGKILL)                                   # mid-replay, after the first rock
        launch.wait_for_line("restarting three_view", 30)
        launch.wait_for_line("calibration restored from", 60)
        assert player.wait(180) == 0, player.output
        time.sleep(3.0)
        recorded = harness.stop_recorder(recorder, output)
    finally:
        launch.interrupt()
    assert calibration.is_file()
    stamps = {stamp_to_ns(m.header.stamp) for m in recorded.of("/conveyor/particle_volume")}
    rocks = [t["stamp_ns"] for t in truth if t["kind"] == "rock"]
    assert rocks[0] in stamps                                          # before the kill
    # the first rock's last orientation comes before the next calibration triplet: measured
    # only because the restarted node restored the calibration from its file
    assert rocks[2] in stamps, (sorted(stamps), rocks)
    assert set(rocks[3:]) <= stamps                                    # and everything after


def test_recorder_killed_loses_at_most_a_second_and_reindex_repairs_the_bag(harness, tmp_path):
    bag = write_image_bag(tmp_path / "images", count=400, width=320, height=240, rate_hz=40.0, seed=5)
    output = tmp_path / "killed"
    recorder = harness.agg("record", "-o", str(output), "/camera/image_raw", name="recorder")
    player = harness.agg("play", str(bag), "--wait-for-subscribers", "60", name="player")
    recorder.wait_for_line("recording /camera/image_raw", 60)          # once the player's topic is up
    time.sleep(4.0)                                                    # about 40% of the bag
    killed_at_ns = time.time_ns()
    recorder.kill()                                                    # SIGKILL: no footer, no summary
    player.wait(120)
    from agg_core.errors import BagError
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Image

    assert (output / "metadata.yaml").is_file()                        # written at start, kept current
    images, log_times = [], []
    try:
        for message in BagReader(output).messages():
            images.append(deserialize_message(message.data, Image))
            log_times.append(message.log_time_ns)
        damaged = ""
    except BagError as error:                                          # after every readable message
        damaged = str(error)
    assert "truncated" in damaged and f"after {len(images)} readable messages" in damaged
    original = read_bag_messages(bag).of("/camera/image_raw")
    assert 0 < len(images) < len(original)
    stamps = [stamp_to_ns(m.header.stamp) for m in images]
    assert stamps == [stamp_to_ns(m.header.stamp) for m in original[:len(images)]]  # a prefix, intact
    # the recorder checkpoints every second: what it had received up to about a second
    # before the kill is on disk (log times are the recorder's receive times)
    assert killed_at_ns - log_times[-1] < 1.6e9, (killed_at_ns - log_times[-1]) / 1e9
    code, text = harness.run_agg("bag", "info", str(output))
    assert code == 3 and "agg bag reindex" in text, text               # damaged: says so and how to repair
    with open(next(output.glob("*.mcap")), "rb") as stream:            # the ordinary reader cannot read it
        try:
            ordinary = sum(1 for _ in make_reader(stream).iter_messages())
        except Exception:  # noqa: BLE001 - whichever error the mcap library raises
            ordinary = -1
    assert ordinary != len(images)

    code, text = harness.run_agg("bag", "reindex", str(output))
    assert code == 0 and f"reindexed {len(images)} messages" in text, text
    code, text = harness.run_agg("bag", "info", str(output))
    assert code == 0 and f"Count: {len(images)}" in text, text
    with open(next(output.glob("*.mcap")), "rb") as stream:
        reader = make_reader(stream)
        assert reader.get_summary() is not None
        assert [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)] == log_times
    from rosbags.highlevel import AnyReader

    with AnyReader([output]) as reader:                                # rosbags reads the repaired bag
        assert sum(1 for _ in reader.messages()) == len(images)
    assert list(output.glob("*.mcap.orig"))                            # the original kept beside it


def test_player_interrupted_and_resumed_delivers_every_message_once(harness, tmp_path):
    bag = write_image_bag(tmp_path / "images", count=120, width=64, height=48, rate_hz=30.0, seed=6)
    recorder, output = harness.start_recorder(["/camera/image_raw"], wait_for_topics=False)
    player = harness.agg("play", str(bag), "--wait-for-subscribers", "60", name="player")
    recorder.wait_for_line("recording /camera/image_raw", 60)
    time.sleep(2.5)
    assert player.interrupt() == 130
    start = re.search(r"resume with --start ([0-9.]+)", player.output).group(1)
    code, text = harness.play(bag, "--start", start)
    assert code == 0, text
    recorded = harness.stop_recorder(recorder, output)
    stamps = [stamp_to_ns(m.header.stamp) for m in recorded.of("/camera/image_raw")]
    expected = [stamp_to_ns(m.header.stamp) for m in read_bag_messages(bag).of("/camera/image_raw")]
    assert 0 < float(start) < 4.0
    assert stamps == expected                                          # none lost, none twice, in order


def test_domains_keep_graphs_apart(tmp_path):
    bag = write_image_bag(tmp_path / "images", count=60, width=32, height=24, rate_hz=30.0)
    first = ReplayHarness(tmp_path / "a", isolated_ros_environment(domain_id=151))
    second = ReplayHarness(tmp_path / "b", isolated_ros_environment(domain_id=152))
    try:
        recorder, output = second.start_recorder(["/camera/image_raw"], wait_for_topics=False)
        player = first.agg("play", str(bag), "--loop", "--wait-for-subscribers", "0", name="player")
        time.sleep(3.0)
        code, listing = second.run_agg("topic", "list")
        assert "/camera/image_raw" not in listing
        assert "recording /camera/image_raw" not in recorder.output    # it never saw the topic
        recorded = second.stop_recorder(recorder, output)
        assert recorded.count("/camera/image_raw") == 0
        player.interrupt()
        # the same recorder on the player's domain gets them
        recorded = first.replay(bag, ["/camera/image_raw"])
        assert recorded.count("/camera/image_raw") == 60
    finally:
        first.close()
        second.close()


def test_input_size_cap_is_a_parameter(harness):
    graph = {"nodes": [_three_view({"max_image_pixels": 100_000})]}      # the bag's images are 172,800 px
    recorded = harness.replay(CONVEYOR_BAG, ["/conveyor/particle_volume", "/diagnostics"], graph=graph,
                              ready_line="three-view rig on", settle_s=2.0)
    assert recorded.count("/conveyor/particle_volume") == 0
    messages = [s.message for a in recorded.of("/diagnostics") for s in a.status if not s.name.endswith("counters")]
    assert messages and all("exceeds the cap of 100000 pixels" in m for m in messages if "refused" in m)


def test_memory_growth_reads_a_leak_not_the_swing_between_messages():
    from agg_tools.testing.process import memory_report

    rng = np.random.default_rng(0)
    swinging = list(450_000 + rng.integers(-40_000, 40_000, 200))      # +-40 MiB between messages, no leak
    swinging[-1] = 490_000                                             # ends on a peak
    flat = memory_report([300_000] * 20 + swinging, warm_index=20)
    assert abs(flat["rss_growth_pct"]) < 5.0
    leaking = memory_report([450_000 + 1_000 * k for k in range(200)], warm_index=0)   # 1 MiB per sample
    assert leaking["rss_growth_pct"] > 30.0
    assert memory_report([450_000] * 10, warm_index=None)["rss_growth_pct"] is None


def test_sustained_load_drops_by_policy_and_accounts_for_every_image():
    """A short run of the load benchmark: 10 Hz triplets of 1.2 MP images, faster than the
    node measures on 2 cores."""
    done = subprocess.run([sys.executable, str(REPO / "tools" / "load_three_view.py"), "--duration", "15", "--rate", "10",
                           "--warmup", "5"], capture_output=True, text=True, timeout=300, cwd=REPO)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["accounted"], (report, done.stderr[-3000:])
    counters = report["counters"]
    assert counters["dropped"] > 0 and report["measured"] > 10
    assert counters["diagnosed"] == 0
    assert report["latency_s"]["max"] < 5.0                           # bounded: a queue of two, not a backlog
    assert report["rss_growth_pct"] < 10.0


def _corpus_bag(path: Path) -> tuple[Path, list[tuple[str, str, str]], int]:
    """Calibration, then each bad image (top view) and each bad CameraInfo (front) followed
    by a good triplet, then an out-of-order and a duplicate triplet. Returns the bag, the
    expected (input, reason) diagnostics and the number of triplets."""
    from agg_ros.convert import ns_to_stamp
    from agg_tools.bag import BagWriter, message_definition
    from agg_tools.bag.qos import RELIABLE_VOLATILE
    from agg_tools.testing.corpus import bad_camera_infos, bad_images
    from rclpy.serialization import serialize_message

    source = read_bag_messages(CONVEYOR_BAG)
    views = ("top", "front", "side")
    image = {v: source.of(f"/conveyor/{v}/image_raw") for v in views}
    info = {v: source.of(f"/conveyor/{v}/camera_info") for v in views}
    plan, expected = [(0, {})], []
    for name, bad, reason in bad_images(image["top"][1]):
        plan += [(1, {"top/image_raw": bad}), (1, {})]
        expected.append(("top/image_raw", reason, name))
    for name, bad, reason in bad_camera_infos(info["front"][2]):
        plan.append((2, {"front/camera_info": bad}))
        expected.append(("front/camera_info", reason, name))
    start = stamp_to_ns(image["top"][0].header.stamp)
    stamps = [start + i * 500_000_000 for i in range(len(plan))]
    plan.append((3, {}))                                  # out of order: stamped before the last one
    stamps.append(stamps[-1] - 200_000_000)
    plan.append((2, {}))                                  # a duplicate of the last good triplet
    stamps.append(stamps[-3])
    expected += [("top/image_raw", "late", "out_of_order"), ("top/image_raw", "late", "duplicate")]
    with BagWriter(path) as writer:
        for v in views:
            writer.add_topic(f"/conveyor/{v}/image_raw", "sensor_msgs/msg/Image",
                             message_definition("sensor_msgs/msg/Image"), [RELIABLE_VOLATILE])
            writer.add_topic(f"/conveyor/{v}/camera_info", "sensor_msgs/msg/CameraInfo",
                             message_definition("sensor_msgs/msg/CameraInfo"), [RELIABLE_VOLATILE])
        for log_index, ((k, faults), stamp) in enumerate(zip(plan, stamps)):
            log_time = start + log_index * 500_000_000    # the recording order; stamps may run backwards
            for v in views:
                for kind, message in (("camera_info", info[v][k]), ("image_raw", image[v][k])):
                    message = faults.get(f"{v}/{kind}", message)
                    message.header.stamp = ns_to_stamp(stamp)
                    writer.write(f"/conveyor/{v}/{kind}", log_time, serialize_message(message))
    return path, expected, len(plan)


def test_bad_input_corpus_is_diagnosed_and_every_image_accounted(harness, tmp_path):
    bag, expected, triplets = _corpus_bag(tmp_path / "corpus")
    graph = {"nodes": [_three_view({"timeout_s": 1.0})]}
    recorded = harness.replay(bag, ["/conveyor/particle_volume", "/diagnostics"], graph=graph,
                              ready_line="three-view rig on", settle_s=4.0)
    statuses = [s for a in recorded.of("/diagnostics") for s in a.status]
    problems = [(s.name.rsplit(": ", 1)[-1], s.message) for s in statuses if not s.name.endswith(": counters")]
    text = "\n".join(f"{n}: {m}" for n, m in problems)
    for input_name, reason, case in expected:
        assert any(n == input_name and reason in m for n, m in problems), f"{case}: no diagnostic\n{text}"
    # the good triplet after each bad image, and those with a bad CameraInfo (ignored)
    bad_image_cases = sum(1 for input_name, _, _ in expected if input_name == "top/image_raw") - 2
    bad_info_cases = sum(1 for input_name, _, _ in expected if input_name == "front/camera_info")
    assert recorded.count("/conveyor/particle_volume") == bad_image_cases + bad_info_cases
    last = [s for s in statuses if s.name.endswith(": counters")][-1]
    counters = {kv.key: int(kv.value) for kv in last.values}
    images = 3 * triplets
    assert counters["received"] == images
    assert counters["answered"] + counters["diagnosed"] + counters["dropped"] == images, counters


def test_bad_parameters_stop_the_node_with_one_line(harness):
    for parameters, words in (({"queue_depth": 0}, "queue_depth=0"), ({"drop_policy": "random"}, "drop_policy"),
                              ({"view_axes": ["top:+x,-y", "front:+x"]}, "view_axes"),
                              ({"ball_diameter_m": -1.0}, "ball_diameter_m")):
        launch = harness.launch({"nodes": [_three_view(parameters)]})
        assert launch.wait(60) == 7, launch.output                      # the node died: exit 7 from launch
        assert words in launch.output and "Traceback" not in launch.output, launch.output


def test_bad_clouds_are_refused_with_their_reason():
    import numpy as np
    from agg_ros.convert import ConversionError, pointcloud2_to_xyz, xyz_to_pointcloud2
    from agg_tools.testing.corpus import bad_clouds

    good = xyz_to_pointcloud2(np.random.default_rng(0).uniform(-1, 1, (500, 3)).astype(np.float32))
    for name, cloud, reason in bad_clouds(good):
        if not reason:                                   # NaN/Inf and empty parse; the consumer decides
            assert np.isfinite(pointcloud2_to_xyz(cloud)).all(), name
            continue
        try:
            pointcloud2_to_xyz(cloud)
        except ConversionError as error:
            assert reason in str(error), (name, str(error))
        else:
            raise AssertionError(f"{name}: accepted")


def test_agg_diagnostics_shows_the_counters_and_problems(harness, tmp_path):
    bag, _, triplets = _corpus_bag(tmp_path / "corpus")
    launch = harness.launch({"nodes": [_three_view({})]})
    try:
        launch.wait_for_line("three-view rig on", 60)
        watcher = harness.agg("diagnostics", "--duration", "25", "--problems", "2", name="diagnostics")
        code, text = harness.play(bag)
        assert code == 0, text
        assert watcher.wait(60) == 0
    finally:
        launch.interrupt()
    lines = watcher.output.splitlines()
    assert lines[0].split() == ["node", "received", "answered", "diagnosed", "dropped", "lives"]
    row = next(line for line in lines if line.startswith("/conveyor/three_view"))
    received, answered, diagnosed, dropped, lives = (int(v) for v in row.split()[1:])
    assert lives == 1
    assert received == 3 * triplets and answered + diagnosed + dropped == received and diagnosed > 0
    assert any(line.strip().startswith("WARN") for line in lines)


def test_recorder_under_sustained_lidar_load_loses_nothing():
    """A short run of the recorder load benchmark: 10 Hz clouds of 200k points (2.4 MB)."""
    done = subprocess.run([sys.executable, str(REPO / "tools" / "load_recorder.py"), "--duration", "10", "--rate", "10",
                           "--warmup", "4"], capture_output=True, text=True, timeout=300, cwd=REPO)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["sent"] >= 90 and report["recorded"] == report["sent"], report
    assert report["lost"] == 0 and report["out_of_order"] == 0 and report["recorder_exit"] == 0
    assert report["rss_growth_pct"] < 10.0


def test_recorder_node_publishes_its_counters(harness, tmp_path):
    bag = write_image_bag(tmp_path / "images", count=40, width=32, height=24, rate_hz=40.0)
    graph = {"nodes": [{"name": "recorder", "package": "agg_capture", "executable": "bag_recorder",
                        "parameters": {"output": str(tmp_path / "out"), "topics": ["/camera/image_raw"]}}]}
    launch = harness.launch(graph)
    try:
        watcher = harness.agg("diagnostics", "--duration", "20", "--node", "/recorder", name="diagnostics")
        code, text = harness.play(bag)
        assert code == 0, text
        assert watcher.wait(60) == 0
    finally:
        launch.interrupt()
    row = next(line for line in watcher.output.splitlines() if line.startswith("/recorder"))
    assert [int(v) for v in row.split()[1:]] == [40, 40, 0, 0, 1], watcher.output   # and one life


def test_a_node_killed_mid_replay_accounts_for_every_input_over_its_lives(harness, tmp_path):
    photo_bag = REPO / "bags" / "sim_stockpile_photos"
    graph = {"nodes": [{"name": "stockpile_2d", "package": "agg_segment2d", "executable": "stockpile_2d",
                        "namespace": "stockpile", "parameters": {"camera": "/camera", "queue_depth": 4},
                        "restart": "on-failure", "max_restarts": 2, "restart_delay_s": 0.2}]}
    launch = harness.launch(graph)
    try:
        pid = int(re.search(r"pid (\d+)", launch.wait_for_line("started stockpile_2d", 30)).group(1))
        launch.wait_for_line("stockpile photos on", 120)
        recorder, output = harness.start_recorder(["/stockpile/instances", "/diagnostics"])
        # 6 photos 4 s apart: the kill lands while photos keep coming
        player = harness.agg("play", str(photo_bag), "--rate", "0.25", "--wait-for-subscribers", "60", name="player")
        launch.wait_for_line(re.compile(r"image at \d+ ns: \d+ rocks, scale "), 120)
        os.kill(pid, signal.SIGKILL)
        launch.wait_for_line("restarting stockpile_2d", 30)
        launch.wait_for_line("stockpile photos on", 120, count=2)
        assert player.wait(180) == 0, player.output
        time.sleep(3.0)
        recorded = harness.stop_recorder(recorder, output)
    finally:
        launch.interrupt()
    counters = recorded.counters(node="/stockpile/stockpile_2d")
    assert counters["lives"] == 2, counters
    # counted on over the restart, not from 0: every answer of both lives is in the counters
    assert counters["answered"] == recorded.count("/stockpile/instances") >= 2, counters
    assert counters["received"] == counters["answered"] + counters["diagnosed"] + counters["dropped"], counters
    assert counters["received"] <= 6
    assert re.search(r"stockpile_2d: 2 lives, down \d+\.\d s in all .* over its lives received "
                     rf"{counters['received']}, answered {counters['answered']}", launch.output), launch.output


def test_an_exception_in_any_callback_is_diagnosed_and_the_node_serves_on():
    import rclpy
    from agg_ros.diagnostics import NodeDiagnostics
    from agg_ros.node import GuardedNode
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    class Flaky(GuardedNode):
        def __init__(self, **kwargs):
            super().__init__("flaky", **kwargs)
            self.diagnostics = NodeDiagnostics(self, period_s=0)
            self.answered, self.ticks = [], 0
            self.create_subscription(String, "words", self.on_words, 10)
            self.create_timer(0.01, self.on_tick)
            self.create_service(Trigger, "poke", self.on_poke)

        def on_words(self, message: String) -> None:
            self.diagnostics.count("received")
            if message.data == "bad":
                raise ValueError("a word the node cannot take")
            self.answered.append(message.data)
            self.diagnostics.count("answered")

        def on_tick(self) -> None:
            self.ticks += 1
            if self.ticks == 1:
                raise RuntimeError("first tick fails")

        def on_poke(self, request, response):
            raise KeyError("no poke")

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(isolated_ros_environment()["ROS_DOMAIN_ID"]))
    try:
        node = Flaky(context=context)
        sender = rclpy.create_node("sender", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.add_node(sender)
        publisher = sender.create_publisher(String, "words", 10)
        client = sender.create_client(Trigger, "poke")
        deadline = time.monotonic() + 20
        while publisher.get_subscription_count() < 1 or not client.service_is_ready():
            executor.spin_once(timeout_sec=0.05)
            assert time.monotonic() < deadline, "no discovery"
        for word in ("one", "bad", "two"):
            publisher.publish(String(data=word))
        future = client.call_async(Trigger.Request())
        while (len(node.answered) < 2 or not future.done() or node.ticks < 3) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)       # unguarded, the first exception would end this loop
        assert node.answered == ["one", "two"]
        assert node.ticks >= 3
        assert future.result().success is False and "no poke" in future.result().message
        assert dict(node.diagnostics.counters) == {"received": 3, "answered": 2, "diagnosed": 1, "dropped": 0}
        executor.shutdown()
        node.destroy_node()
        sender.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
