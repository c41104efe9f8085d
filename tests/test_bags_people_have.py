"""Bags people already have: a rosbag2 bag that recorded services beside its topics, a
sqlite3 bag (rosbag2's storage before Iron) and a ROS 1 bag from a field archive. Each plays,
directly or after one `agg bag convert`."""

from __future__ import annotations

from agg_core.errors import ExitCode
from agg_tools.bag import BagWriter, message_definition
from agg_tools.bag.qos import RELIABLE_VOLATILE
from rclpy.serialization import serialize_message
from std_msgs.msg import String

RELIABLE = [RELIABLE_VOLATILE]


def test_a_bag_with_a_service_event_topic_plays_its_other_topics(harness, tmp_path):
    # what `ros2 bag record --all --all-services` (Jazzy) writes beside the topics: service
    # events, whose types (example_interfaces here) this machine has not installed
    event_type = "example_interfaces/srv/AddTwoInts_Event"
    event_definition = ("service_msgs/ServiceEventInfo info\nAddTwoInts_Request[<=1] request\n"
                        "AddTwoInts_Response[<=1] response\n")
    bag = tmp_path / "with_services"
    with BagWriter(bag) as writer:
        writer.add_topic("/chatter", "std_msgs/msg/String", message_definition("std_msgs/msg/String"), RELIABLE)
        writer.add_topic("/add_two_ints/_service_event", event_type, event_definition, RELIABLE)
        for i in range(20):
            writer.write("/chatter", 1_000_000 + i * 1_000, serialize_message(String(data=f"m{i}")))
            writer.write("/add_two_ints/_service_event", 1_000_500 + i * 1_000, b"\x00\x01\x00\x00")
    recorder, output = harness.start_recorder(["/chatter"], wait_for_topics=False)
    code, text = harness.play(bag)
    assert code == 0, text
    assert "not playing /add_two_ints/_service_event" in text and event_type in text, text
    recorded = harness.stop_recorder(recorder, output).of("/chatter")
    assert [m.data for m in recorded] == [f"m{i}" for i in range(20)]
    # named explicitly, the topic that cannot play is an error, with the reason
    code, text = harness.run_agg("play", str(bag), "--topics", "/add_two_ints/_service_event")
    assert code == ExitCode.NO_TYPE_DEFINITION and "AddTwoInts_Event" in text, text


def test_sqlite3_and_ros1_bags_are_refused_with_the_command_then_converted_and_played(harness, tmp_path):
    from rosbags.rosbag1 import Writer as Ros1Writer
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Ros2Writer
    from rosbags.typesys import Stores, get_typestore

    words = [f"m{i}" for i in range(10)]
    jazzy, noetic = get_typestore(Stores.ROS2_JAZZY), get_typestore(Stores.ROS1_NOETIC)
    with Ros2Writer(tmp_path / "sqlite", version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        connection = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=jazzy)
        for i, word in enumerate(words):
            text = jazzy.types["std_msgs/msg/String"](data=word)
            writer.write(connection, 1_000_000 + i * 1_000, jazzy.serialize_cdr(text, "std_msgs/msg/String"))
    with Ros1Writer(tmp_path / "field.bag") as writer:
        connection = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=noetic)
        for i, word in enumerate(words):
            text = noetic.types["std_msgs/msg/String"](data=word)
            writer.write(connection, 1_000_000 + i * 1_000, noetic.serialize_ros1(text, "std_msgs/msg/String"))
    code, text = harness.run_agg("play", str(tmp_path / "sqlite"))
    assert code == ExitCode.BAD_BAG and "agg bag convert" in text, text
    for source in ("sqlite", "field.bag"):
        converted = tmp_path / f"{source}_mcap"
        code, text = harness.run_agg("bag", "convert", str(tmp_path / source), "--out", str(converted))
        assert code == 0 and "10 messages on 1 topics" in text, text
        recorder, output = harness.start_recorder(["/chatter"], wait_for_topics=False)
        code, text = harness.play(converted)
        assert code == 0, text
        assert [m.data for m in harness.stop_recorder(recorder, output).of("/chatter")] == words, source


def test_record_splits_by_size_and_by_duration_as_rosbag2_does(harness, tmp_path):
    from agg_tools.bag import BagReader
    from agg_tools.testing import read_bag_messages
    from agg_tools.testing.bags import write_image_bag

    source = write_image_bag(tmp_path / "images", count=60, width=160, height=120, rate_hz=20.0)   # 57.6 kB each
    sent = [m.header.stamp for m in read_bag_messages(source).of("/camera/image_raw")]
    for option, value in (("--max-bag-size", "1000000"), ("--max-bag-duration", "1")):
        output = tmp_path / f"split{option}"
        recorder = harness.agg("record", "-o", str(output), option, value, "/camera/image_raw", name="recorder")
        code, text = harness.play(source)
        assert code == 0, text
        harness.stop_recorder(recorder, output)
        reader = BagReader(output)
        assert len(reader.files) >= 2, (option, reader.files)            # 3.5 MB over 3 s: split
        assert [f.name for f in reader.files][:2] == [f"{output.name}_0.mcap", f"{output.name}_1.mcap"]
        if option == "--max-bag-size":
            assert all(f.stat().st_size < 1_000_000 + 2 * 57_600 + 20_000 for f in reader.files[:-1])
        recorded = [m.header.stamp for m in read_bag_messages(output).of("/camera/image_raw")]
        assert recorded == sent, option                                   # every message once, in order
        assert reader.message_count == len(sent)
