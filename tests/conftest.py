"""Fixtures of the replay-test harness (agg_core.testing) and shared paths."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from agg_core.testing import ReplayHarness, isolated_ros_environment

REPO = Path(__file__).resolve().parents[1]
SHARED_BAGS = REPO.parent / "shared" / "data" / "ros2-bags"


@pytest.fixture(scope="session", autouse=True)
def interface_cache(tmp_path_factory) -> Path:
    """Generated message packages of this test session (types known only from bags)."""
    path = tmp_path_factory.mktemp("interface-cache")
    os.environ["AGG_INTERFACE_CACHE"] = str(path)
    return path


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Environment of an isolated graph: its own ROS_DOMAIN_ID, localhost discovery,
    the shipped Fast DDS profile."""
    return isolated_ros_environment()


@pytest.fixture
def harness(tmp_path, ros_env):
    h = ReplayHarness(tmp_path, ros_env)
    yield h
    h.close()


@pytest.fixture
def shared_bags() -> Path:
    if not SHARED_BAGS.is_dir():
        pytest.skip(f"real rosbag2 bags not found at {SHARED_BAGS}")
    return SHARED_BAGS
