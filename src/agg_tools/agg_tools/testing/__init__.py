"""Replay-test harness: start nodes, play a bag, record their output, decode it."""

from agg_tools.testing.replay import (
    AggProcess,
    RecordedBag,
    ReplayHarness,
    isolated_ros_environment,
    read_bag_messages,
)

__all__ = ["AggProcess", "RecordedBag", "ReplayHarness", "isolated_ros_environment", "read_bag_messages"]
