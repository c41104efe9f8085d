"""The three real rosbag2 bags from ros2/rosbag2's test resources play onto the graph."""

from __future__ import annotations

from agg_tools.testing import read_bag_messages


def _fields(message):
    return {name: getattr(message, name) for name in message.get_fields_and_field_types()}


def _equal(a, b) -> bool:
    if hasattr(a, "get_fields_and_field_types"):
        return all(_equal(x, y) for x, y in zip(_fields(a).values(), _fields(b).values(), strict=True))
    if hasattr(a, "__len__") and not isinstance(a, (str, bytes)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    return a == b or (a != a and b != b)


def test_talker_bag(harness, shared_bags):
    bag = shared_bags / "talker"
    recorded = harness.replay(bag, ["/topic"], play_args=["--rate", "20", "--topics", "/topic"])
    texts = [m.data for m in recorded.of("/topic")]
    original = [m.data for m in read_bag_messages(bag).of("/topic")]
    assert len(original) == 10
    assert texts == original


def test_cdr_test_bag_with_types_known_only_from_its_schemas(harness, shared_bags):
    """test_msgs is not installed: its types are generated from the bag's schemas."""
    import importlib.util

    assert importlib.util.find_spec("test_msgs") is None or "interface-cache" in str(
        importlib.util.find_spec("test_msgs").origin)
    bag = shared_bags / "cdr_test"
    recorded = harness.replay(bag, ["/array_topic", "/test_topic"])
    original = read_bag_messages(bag)
    for topic, count in (("/array_topic", 4), ("/test_topic", 3)):
        sent, received = original.of(topic), recorded.of(topic)
        assert len(sent) == count and len(received) == count
        assert all(_equal(a, b) for a, b in zip(sent, received))


def test_split_bag_plays_all_messages_in_time_order(harness, shared_bags):
    bag = shared_bags / "wbag"
    topics = [f"/{name}" for name in ("AAA", "BBB", "CCC", "DDD", "EEE", "FFF", "GGG", "HHH")]
    recorded = harness.replay(bag, topics)
    original = read_bag_messages(bag)
    total = 0
    for topic in topics:
        sent = [m.data for m in original.of(topic.lstrip("/"))]
        received = [m.data for m in recorded.of(topic)]
        assert received == sent, topic
        total += len(received)
    assert total == 6074
