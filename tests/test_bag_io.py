"""rosbag2 MCAP reading and writing without a graph: round trips, other readers, damage."""

from __future__ import annotations

import os
import shutil

import pytest
from agg_core.errors import BagError, TopicNotFoundError
from agg_tools.bag import BagReader, BagWriter, dump_qos_profiles, message_definition, parse_qos_profiles
from agg_tools.bag.msgdefs import split_message_definition
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import String

QOS = [{"history": "keep_last", "depth": 7, "reliability": "best_effort", "durability": "transient_local",
        "liveliness": "automatic", "deadline_ns": 0, "lifespan_ns": 2_500_000_000,
        "liveliness_lease_duration_ns": 0, "avoid_ros_namespace_conventions": False}]


def _write_strings(path, count=50, topic="/chatter"):
    with BagWriter(path, chunk_size=512) as writer:
        writer.add_topic(topic, "std_msgs/msg/String", message_definition("std_msgs/msg/String"), QOS)
        for i in range(count):
            writer.write(topic, 1_000 + i * 10, serialize_message(String(data=f"hello {i}")))
    return path


def test_qos_profiles_round_trip_and_legacy_integers():
    assert parse_qos_profiles(dump_qos_profiles(QOS)) == QOS
    legacy = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  liveliness: 1\n"
    (profile,) = parse_qos_profiles(legacy)
    assert (profile["history"], profile["reliability"], profile["durability"]) == ("unknown", "reliable", "volatile")
    named = "- history: keep_all\n  depth: 3\n  reliability: best_effort\n  durability: volatile\n"
    assert parse_qos_profiles(named)[0]["history"] == "keep_all"
    assert parse_qos_profiles("") == []


def test_message_definition_embeds_dependencies():
    text = message_definition("sensor_msgs/msg/Image")
    assert "MSG: std_msgs/Header" in text and "MSG: builtin_interfaces/Time" in text
    parts = split_message_definition("sensor_msgs/msg/Image", text)
    assert list(parts)[0] == "sensor_msgs/msg/Image"
    assert "std_msgs/msg/Header" in parts and "builtin_interfaces/msg/Time" in parts
    agg = message_definition("agg_msgs/msg/Instance2DArray")
    for dependency in ("agg_msgs/Instance2D", "agg_msgs/Mask", "agg_msgs/Morphology2D", "sensor_msgs/RegionOfInterest"):
        assert f"MSG: {dependency}" in agg


def test_write_read_round_trip(tmp_path):
    bag = _write_strings(tmp_path / "bag")
    reader = BagReader(bag)
    assert reader.message_count == 50
    info = reader.topics["/chatter"]
    assert info.type == "std_msgs/msg/String" and info.offered_qos_profiles == QOS
    assert "string data" in info.message_definition
    messages = list(reader.messages())
    assert [deserialize_message(m.data, String).data for m in messages] == [f"hello {i}" for i in range(50)]
    assert reader.time_bounds_ns() == (1_000, 1_490)
    assert len(list(reader.messages(start_ns=1_100, end_ns=1_200))) == 11
    with pytest.raises(TopicNotFoundError):
        list(reader.messages(topics=["/nope"]))


def test_output_that_exists_is_refused(tmp_path):
    bag = _write_strings(tmp_path / "bag")
    with pytest.raises(BagError, match="output exists"):
        BagWriter(bag)


def test_rosbags_reads_our_bags(tmp_path):
    """The independent rosbags reader and its CDR decoder open what we write."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    bag = _write_strings(tmp_path / "bag")
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        assert reader.message_count == 50
        texts = [typestore.deserialize_cdr(raw, conn.msgtype).data for conn, _, raw in reader.messages()]
    assert texts[0] == "hello 0" and texts[-1] == "hello 49"


def test_mcap_ros2_decoder_reads_our_bags(tmp_path):
    """mcap's own ROS 2 decoder (what Foxglove uses) decodes from the embedded schema."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = _write_strings(tmp_path / "bag")
    with open(bag / "bag_0.mcap", "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        decoded = [m.data for _, _, _, m in reader.iter_decoded_messages()]
    assert decoded[:2] == ["hello 0", "hello 1"]


def test_truncated_bag_yields_intact_messages_then_error(tmp_path):
    bag = _write_strings(tmp_path / "bag", count=400)
    mcap = bag / "bag_0.mcap"
    size = mcap.stat().st_size
    with open(mcap, "r+b") as stream:
        stream.truncate(size * 2 // 3)
    reader = BagReader(bag)
    seen = []
    with pytest.raises(BagError, match="truncated or corrupted after"):
        for message in reader.messages():
            seen.append(deserialize_message(message.data, String).data)
    assert 100 < len(seen) < 400
    assert seen == [f"hello {i}" for i in range(len(seen))]


def test_bag_without_metadata_or_footer_is_read(tmp_path):
    """What a recorder killed hard leaves: no metadata.yaml, no summary."""
    bag = _write_strings(tmp_path / "bag", count=300)
    os.remove(bag / "metadata.yaml")
    mcap = bag / "bag_0.mcap"
    with open(mcap, "r+b") as stream:
        stream.truncate(mcap.stat().st_size - 200)
    reader = BagReader(bag)
    assert reader.topics["/chatter"].type == "std_msgs/msg/String"
    seen = []
    with pytest.raises(BagError):
        for message in reader.messages():
            seen.append(message)
    assert len(seen) > 200


def test_not_an_mcap_file(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(os.urandom(4096))
    with pytest.raises(BagError, match="not an MCAP file"):
        BagReader(bad)


def test_metadata_naming_missing_files(tmp_path):
    bag = _write_strings(tmp_path / "bag")
    shutil.move(bag / "bag_0.mcap", tmp_path / "elsewhere.mcap")
    with pytest.raises(BagError, match="missing"):
        BagReader(bag)


def test_split_bag_is_merged_in_time_order(shared_bags):
    reader = BagReader(shared_bags / "wbag")
    assert len(reader.files) == 5
    times = [m.log_time_ns for m in reader.messages()]
    assert len(times) == 6074 == reader.message_count
    assert times == sorted(times)
