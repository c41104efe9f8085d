"""Bad input to `agg`: one clear line, a distinct exit code, no traceback, nothing lost."""

from __future__ import annotations

import os

import pytest
from agg_core.errors import ExitCode
from agg_ros.convert import stamp_to_ns
from agg_tools.bag import BagReader, BagWriter, message_definition
from agg_tools.testing import read_bag_messages
from agg_tools.testing.bags import write_image_bag
from rclpy.serialization import serialize_message
from std_msgs.msg import String

RELIABLE = [{"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
             "liveliness": "automatic", "deadline_ns": 0, "lifespan_ns": 0, "liveliness_lease_duration_ns": 0,
             "avoid_ros_namespace_conventions": False}]


def _one_line_error(output: str, code: int, expected_code: int, text: str) -> None:
    assert code == expected_code, output
    assert "Traceback" not in output
    errors = [line for line in output.splitlines() if "error:" in line]
    assert len(errors) == 1 and text in errors[0], output


def _string_bag(path, count=300, type_name="std_msgs/msg/String", definition=None, chunk_size=1024):
    with BagWriter(path, chunk_size=chunk_size) as writer:
        writer.add_topic("/chatter", type_name,
                         message_definition(type_name) if definition is None else definition, RELIABLE)
        for i in range(count):
            writer.write("/chatter", 1_000_000 + i * 1_000, serialize_message(String(data=f"m{i}")))
    return path


def test_missing_bag(harness, tmp_path):
    code, output = harness.run_agg("play", str(tmp_path / "nothing"))
    _one_line_error(output, code, ExitCode.BAD_BAG, "no such bag")


def test_corrupted_file(harness, tmp_path):
    bad = tmp_path / "junk.mcap"
    bad.write_bytes(os.urandom(10_000))
    for verb in (("play",), ("bag", "info")):
        code, output = harness.run_agg(*verb, str(bad))
        _one_line_error(output, code, ExitCode.BAD_BAG, "not an MCAP file")


def test_truncated_bag_plays_what_is_intact_then_fails(harness, tmp_path):
    bag = _string_bag(tmp_path / "cut", count=300)
    mcap = bag / "cut_0.mcap"
    with open(mcap, "r+b") as stream:
        stream.truncate(mcap.stat().st_size // 2)
    recorder, output = harness.start_recorder(["/chatter"], wait_for_topics=False)
    code, text = harness.play(bag, "--rate", "100")
    _one_line_error(text, code, ExitCode.BAD_BAG, "truncated or corrupted after")
    recorded = harness.stop_recorder(recorder, output).of("/chatter")
    assert 50 < len(recorded) < 300
    assert [m.data for m in recorded] == [f"m{i}" for i in range(len(recorded))]
    code, info = harness.run_agg("bag", "info", str(bag))
    assert code == ExitCode.BAD_BAG and "Messages:" in info and "agg bag reindex" in info   # damaged: says how to repair


def test_type_with_no_definition(harness, tmp_path):
    bag = _string_bag(tmp_path / "unknown", count=3, type_name="mystery_msgs/msg/Thing", definition="")
    code, output = harness.run_agg("play", str(bag))
    _one_line_error(output, code, ExitCode.NO_TYPE_DEFINITION, "mystery_msgs/msg/Thing has no definition")


def test_topic_not_in_bag(harness, tmp_path):
    bag = _string_bag(tmp_path / "bag", count=3)
    code, output = harness.run_agg("play", str(bag), "--topics", "/nope")
    _one_line_error(output, code, ExitCode.TOPIC_NOT_FOUND, "no topic /nope in the bag")


def test_topic_not_on_graph(harness):
    code, output = harness.run_agg("echo", "/nope", "--timeout", "1")
    _one_line_error(output, code, ExitCode.TOPIC_NOT_FOUND, "topic /nope not found on the graph")
    code, output = harness.run_agg("record", "-o", "out", "/nope", "--topic-timeout", "1")
    _one_line_error(output, code, ExitCode.TOPIC_NOT_FOUND, "did not appear")
    assert read_bag_messages(harness.workdir / "out").messages == {}  # the empty bag is still valid


def test_bad_arguments(harness, tmp_path):
    bag = _string_bag(tmp_path / "bag", count=3)
    code, output = harness.run_agg("play", str(bag), "--rate", "0")
    _one_line_error(output, code, ExitCode.USAGE, "--rate must be positive")
    code, output = harness.run_agg("record", "-o", "x")
    _one_line_error(output, code, ExitCode.USAGE, "give topics to record or --all")
    code, output = harness.run_agg("record", "-o", str(bag), "--all")
    _one_line_error(output, code, ExitCode.BAD_BAG, "output exists")


@pytest.mark.parametrize("stop_signal", ["SIGINT", "SIGTERM"])
def test_recorder_stopped_mid_stream_keeps_everything_it_received(harness, tmp_path, stop_signal):
    import signal
    import time

    bag = write_image_bag(tmp_path / "images", count=400, width=160, height=120, rate_hz=100.0)
    recorder, output = harness.start_recorder(["/camera/image_raw"], wait_for_topics=False)
    player = harness.agg("play", str(bag), name="player")
    recorder.wait_for_line("recording /camera/image_raw", 30)
    time.sleep(1.5)  # about a third of the bag
    os.killpg(recorder.process.pid, getattr(signal, stop_signal))
    assert recorder.wait(60) == 0, recorder.output
    player.kill()
    reader = BagReader(output)
    written = reader.topics["/camera/image_raw"].message_count
    stats_line = [line for line in recorder.lines if "wrote" in line][0]
    assert f"wrote {written} messages" in stats_line
    assert 20 < written < 400
    stamps = [stamp_to_ns(m.header.stamp) for m in read_bag_messages(output).of("/camera/image_raw")]
    assert len(stamps) == written and stamps == sorted(stamps)

