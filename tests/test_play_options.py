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
