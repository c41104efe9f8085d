"""`agg topic list | info | hz` and `agg bag info` against a live graph and real bags."""

from __future__ import annotations

import re

from agg_tools.testing.bags import write_image_bag


def test_topic_list_info_hz(harness, tmp_path):
    bag = write_image_bag(tmp_path / "images", count=50, width=32, height=24, rate_hz=20.0)
    player = harness.agg("play", str(bag), "--loop", "--wait-for-subscribers", "0", name="player")
    try:
        for _ in range(10):  # discovery of a new process can take a few seconds
            code, listing = harness.run_agg("topic", "list", "-t")
            if "/camera/image_raw" in listing:
                break
        assert code == 0 and "/camera/image_raw [sensor_msgs/msg/Image]" in listing
        code, info = harness.run_agg("topic", "info", "/camera/image_raw", "-v")
        assert code == 0, info
        assert "Type: sensor_msgs/msg/Image" in info and "Publisher count: 1" in info
        assert re.search(r"Publisher: /agg_player reliability=reliable durability=volatile", info)
        code, hz = harness.run_agg("topic", "hz", "/camera/image_raw", "--count", "3")
        assert code == 0, hz
        rates = [float(r) for r in re.findall(r"average rate: ([0-9.]+)", hz)]
        assert rates and 15.0 < rates[-1] < 25.0
    finally:
        player.interrupt()


def test_bag_info_of_real_bags(harness, shared_bags):
    code, output = harness.run_agg("bag", "info", str(shared_bags / "wbag"))
    assert code == 0
    assert "Messages:          6074" in output
    assert output.count("mcap") >= 5
    code, output = harness.run_agg("bag", "info", str(shared_bags / "cdr_test"))
    assert "Topic: /array_topic | Type: test_msgs/msg/Arrays | Count: 4" in output
