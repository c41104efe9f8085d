"""Fixtures of the replay-test harness (agg_tools.testing) and shared paths."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from agg_core.numeric_platform import pin_portable_simd

# Before anything imports numpy: the suite runs numpy's loops capped at AVX2, as `agg` does,
# so seeded generators (library meshes, MuJoCo piles, renders) give the same rocks and the
# tests the same figures on AVX2 and AVX-512 machines (agg_core.numeric_platform says why;
# uncapped, an AVX-512 machine failed two tolerances on 2026-12-20).
NUMPY_CAPPED = pin_portable_simd()
if not NUMPY_CAPPED and "NPY_DISABLE_CPU_FEATURES" not in os.environ and "NPY_ENABLE_CPU_FEATURES" not in os.environ:
    print("tests: numpy was imported before conftest, its SIMD loops are not capped at AVX2", file=sys.stderr)

import pytest  # noqa: E402
from agg_tools.testing import ReplayHarness, isolated_ros_environment  # noqa: E402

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


# The slowest test files, slowest first (each file's summed test times from a fresh clone's
# `pytest --junitxml` on 2 cores, 2026-12-25). `make test` runs the suite on two pytest-xdist
# workers that take whole files in collection order (`--dist loadfile --no-loadscope-reorder`);
# started first, the long files overlap with the many short ones instead of leaving one worker
# to run them alone at the end (longest first: on that run's times, 31.0 min for both workers
# where the previous list gave 32.3). A file missing from the list only runs later; the order
# changes no result.
SLOWEST_FILES_FIRST = (
    "test_multiview_node.py", "test_reliability.py", "test_colcon.py", "test_sim_world.py",
    "test_completion_cli.py", "test_belt_photos.py", "test_volume.py", "test_multiview.py",
    "test_labelled_photos.py", "test_shape_completion_node.py", "test_maskrcnn.py", "test_launch.py",
    "test_driver_qos.py", "test_particle_model.py", "test_stockpile_2d_node.py", "test_stockpile_completion.py",
)


def pytest_collection_modifyitems(session, config, items) -> None:
    rank = {name: index for index, name in enumerate(SLOWEST_FILES_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))    # stable: within a file, as written
