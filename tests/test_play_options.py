"""`agg play` options and QoS: --start/--duration windows, --remap, recorded QoS offered."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / "bags" / "sensor_smoke"


def test_start_and_duration_select_a_window(harness):
    recorded = harness.replay(SMOKE, ["/rig/camera/image_raw"],
                              play_args=["--topics", "/rig/camera/image_raw", "--start", "1.0", "--duration", "1.0",
                                         "--rate", "4"])
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in recorded.of("/rig/camera/image_raw")]
    first = 1_700_000_000_000_000_000
    assert stamps == [first + i * 100_000_000 for i in range(10, 21)]  # 1.0 s to 2.0 s inclusive


def test_remap_publishes_under_another_name(harness):
    recorder, output = harness.start_recorder(["/belt/image"], wait_for_topics=False)
    code, text = harness.play(SMOKE, "--topics", "/rig/camera/image_raw", "--remap",
                              "/rig/camera/image_raw:=/belt/image", "--rate", "5")
    assert code == 0, text
    assert harness.stop_recorder(recorder, output).count("/belt/image") == 30


def test_recorded_transient_local_qos_is_offered(harness, shared_bags):
    """cdr_test recorded its publishers as reliable + transient local: so does the player."""
    player = harness.agg("play", str(shared_bags / "cdr_test"), "--loop", "--rate", "0.2",
                         "--wait-for-subscribers", "0", name="player")
    try:
        # The bag's test_msgs types are built from its schemas first (cmake, once per test
        # session's interface cache): minutes on a loaded 2-core CI machine. The player says
        # "playing anyway" once its publishers exist (no subscriber is awaited).
        player.wait_for_line("playing anyway", timeout_s=600)
        code, info = harness.run_agg("topic", "info", "/array_topic", "-v", "--spin-time", "60")
        assert code == 0, info + player.output
        assert re.search(r"Publisher: /agg_player reliability=reliable durability=transient_local", info), info
    finally:
        player.interrupt()


def test_delay_waits_after_the_subscribers_matched(harness):
    import time

    recorder, output = harness.start_recorder(["/rig/camera/image_raw"], wait_for_topics=False)
    started = time.monotonic()
    code, text = harness.play(SMOKE, "--topics", "/rig/camera/image_raw", "--duration", "0.2", "--delay", "2.0")
    assert code == 0, text
    assert time.monotonic() - started >= 2.0
    assert harness.stop_recorder(recorder, output).count("/rig/camera/image_raw") == 3
    code, text = harness.play(SMOKE, "--delay", "-1")
    assert code == 2 and "--delay must not be negative" in text


def test_clock_publishes_the_bags_time_and_nodes_with_use_sim_time_run_on_it(harness):
    """`agg play --clock`: /clock carries the bag's time (2023 here, not today's), and a node
    started with use_sim_time stamps its diagnostics with it; its housekeeping timers run on
    (the scan is merged and reported) though the bag's clock stands still."""
    import time

    lidar_bag = REPO / "bags" / "sim_lidar_stockpile"
    scanners = [f"/lidar/l{i:02d}/points" for i in range(15)]
    graph = {"nodes": [{"name": "cloud_merge", "package": "agg_seg3d", "executable": "cloud_merge", "namespace": "lidar",
                        "parameters": {"input_topics": scanners, "output_topic": "/lidar/map/points",
                                       "use_sim_time": True}}]}
    launch = harness.launch(graph)
    try:
        launch.wait_for_line("merging 15", 60)
        # /clock has no publisher before the player starts: the recorder subscribes when it appears
        recorder, output = harness.start_recorder(["/clock", "/diagnostics"], wait_for_topics=False)
        # --delay: /clock (the bag's start, paused) is published while the recorder finds it
        code, text = harness.play(lidar_bag, "--clock", "--delay", "3", "--topics", "/tf_static", *scanners)
        assert code == 0, text
        launch.wait_for_line(re.compile(r"scan at \d+ ns: 15 clouds"), 60)
        time.sleep(2.0)                    # the diagnostics after the scan
        recorded = harness.stop_recorder(recorder, output)
    finally:
        launch.interrupt()
    start = 1_700_000_000 * 10**9

    def ns(stamp):
        return stamp.sec * 10**9 + stamp.nanosec

    clock = [ns(m.clock) for m in recorded.of("/clock")]
    assert clock and all(start <= t < start + 120 * 10**9 for t in clock), clock[:5]
    assert clock == sorted(clock)
    stamps = [ns(array.header.stamp) for array in recorded.of("/diagnostics")]
    assert stamps and all(t == 0 or start <= t < start + 600 * 10**9 for t in stamps), stamps
    assert any(t >= start for t in stamps)


def test_wait_for_holds_the_first_message_until_a_graph_topic_has_its_subscribers(harness):
    """--wait-for TOPIC:N (the bag_player's wait_for_topics): a second recorder that starts
    seconds after the first still gets every message, since the player waits for both; a topic
    nobody subscribes is named when the wait runs out, and the bag plays anyway."""
    import time

    first, first_output = harness.start_recorder(["/rig/camera/image_raw"], wait_for_topics=False)
    player = harness.agg("play", str(SMOKE), "--topics", "/rig/camera/image_raw", "--duration", "0.2",
                         "--wait-for-subscribers", "60", "--wait-for", "/rig/camera/image_raw:2", name="player")
    try:
        first.wait_for_line("recording /rig/camera/image_raw ", 60)
        time.sleep(3.0)                                   # the player would have played by now
        assert player.process.poll() is None, player.output
        second, second_output = harness.start_recorder(["/rig/camera/image_raw"])
        assert player.wait(120) == 0, player.output
    finally:
        if player.process.poll() is None:
            player.interrupt()
    assert harness.stop_recorder(first, first_output).count("/rig/camera/image_raw") == 3
    assert harness.stop_recorder(second, second_output).count("/rig/camera/image_raw") == 3
    code, text = harness.play(SMOKE, "--topics", "/rig/camera/image_raw", "--duration", "0.1",
                              "--wait-for-subscribers", "1", "--wait-for", "/nobody/listens:2")
    assert code == 0 and "/nobody/listens (0 of 2 subscribers)" in text and "playing anyway" in text, text
    code, text = harness.play(SMOKE, "--wait-for", "/x:none")
    assert code == 2 and "TOPIC:N" in text, text
