"""rosbag2-compatible MCAP bags, read and written without ROS (mcap + PyYAML)."""

from agg_tools.bag.msgdefs import message_definition, split_message_definition
from agg_tools.bag.qos import QosDict, dump_qos_profiles, parse_qos_profiles
from agg_tools.bag.reader import BagMessage, BagReader, TopicInfo
from agg_tools.bag.writer import BagWriter

__all__ = [
    "BagMessage",
    "BagReader",
    "BagWriter",
    "QosDict",
    "TopicInfo",
    "dump_qos_profiles",
    "message_definition",
    "parse_qos_profiles",
    "split_message_definition",
]
