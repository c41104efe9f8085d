"""Process environment for ROS 2 transport: the shipped Fast DDS profile and isolation.

No rclpy here: these variables must be set before rclpy creates its DDS participant.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from importlib import resources
from pathlib import Path

__all__ = ["FASTDDS_PROFILE_PATH", "apply_transport_defaults"]

#: Fast DDS XML profile with a large shared-memory segment and socket buffers, so images
#: and point clouds of several MB travel without loss (see the file's header).
FASTDDS_PROFILE_PATH = Path(str(resources.files("agg_ros") / "data" / "fastdds_large_data.xml"))

_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def apply_transport_defaults(env: MutableMapping[str, str] | None = None) -> MutableMapping[str, str]:
    """Point Fast DDS at the shipped profile unless the user chose one.

    A variable that is already set (even to an empty string, to disable the profile) is
    left alone, so a rig keeps its own profile. ROS_DOMAIN_ID and
    ROS_AUTOMATIC_DISCOVERY_RANGE are never changed here: they belong to the user.
    """
    env = os.environ if env is None else env
    if not any(name in env for name in _PROFILE_VARIABLES):
        for name in _PROFILE_VARIABLES:
            env[name] = str(FASTDDS_PROFILE_PATH)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    return env
