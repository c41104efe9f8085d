"""The offered_qos_profiles strings of rosbag2 metadata, as plain dicts.

rosbag2 stores, per topic, a YAML list of the QoS profiles its publishers offered. Older
bags use the rmw enum integers (history: 3), newer ones names (history: keep_last); both
are read. Profiles are written with integers, which every rosbag2 release reads.
"""

from __future__ import annotations

from typing import Any

import yaml

__all__ = ["RELIABLE_VOLATILE", "STATIC_TRANSFORMS", "QosDict", "dump_qos_profiles", "parse_qos_profiles"]

QosDict = dict[str, Any]

#: The profile of a reliable, volatile, keep-last-10 publisher (what bags we write offer).
RELIABLE_VOLATILE: QosDict = {
    "history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
    "liveliness": "automatic", "deadline_ns": 0, "lifespan_ns": 0, "liveliness_lease_duration_ns": 0,
    "avoid_ros_namespace_conventions": False,
}

#: /tf_static as tf2's StaticTransformBroadcaster offers it: reliable, transient local, keep last 1.
STATIC_TRANSFORMS: QosDict = {**RELIABLE_VOLATILE, "depth": 1, "durability": "transient_local"}

_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}
_LIVELINESS = {0: "system_default", 1: "automatic", 2: "manual_by_node", 3: "manual_by_topic",
               4: "unknown", 5: "best_available"}
_POLICIES = {"history": _HISTORY, "reliability": _RELIABILITY, "durability": _DURABILITY,
             "liveliness": _LIVELINESS}


def _duration_ns(value: Any) -> int:
    if isinstance(value, dict):
        return int(value.get("sec", 0)) * 1_000_000_000 + int(value.get("nsec", 0))
    return int(value or 0)


def _policy(name: str, value: Any) -> str:
    table = _POLICIES[name]
    if isinstance(value, int):
        return table.get(value, "unknown")
    text = str(value).strip().lower()
    return text if text in table.values() else "unknown"


def parse_qos_profiles(text: str | list | None) -> list[QosDict]:
    """Parse a rosbag2 offered_qos_profiles value into normalised dicts.

    Keys: history, depth, reliability, durability, liveliness (names as in _POLICIES),
    deadline_ns, lifespan_ns, liveliness_lease_duration_ns, avoid_ros_namespace_conventions.
    An empty or missing value gives an empty list.
    """
    if text in (None, "", []):
        return []
    entries = yaml.safe_load(text) if isinstance(text, str) else text
    if not isinstance(entries, list):
        raise ValueError(f"offered_qos_profiles is not a list: {text!r}")
    profiles = []
    for entry in entries:
        if not isinstance(entry, dict):
            raise ValueError(f"QoS profile is not a mapping: {entry!r}")
        profiles.append({
            "history": _policy("history", entry.get("history", 1)),
            "depth": int(entry.get("depth", 0) or 0),
            "reliability": _policy("reliability", entry.get("reliability", 1)),
            "durability": _policy("durability", entry.get("durability", 2)),
            "liveliness": _policy("liveliness", entry.get("liveliness", 1)),
            "deadline_ns": _duration_ns(entry.get("deadline")),
            "lifespan_ns": _duration_ns(entry.get("lifespan")),
            "liveliness_lease_duration_ns": _duration_ns(entry.get("liveliness_lease_duration")),
            "avoid_ros_namespace_conventions": bool(entry.get("avoid_ros_namespace_conventions", False)),
        })
    return profiles


def _code(name: str, value: str) -> int:
    for code, label in _POLICIES[name].items():
        if label == value:
            return code
    return 0


def _duration(ns: int) -> dict[str, int]:
    return {"sec": int(ns // 1_000_000_000), "nsec": int(ns % 1_000_000_000)}


def dump_qos_profiles(profiles: list[QosDict]) -> str:
    """Inverse of parse_qos_profiles, in the integer form rosbag2 writes."""
    if not profiles:
        return ""
    entries = [{
        "history": _code("history", p["history"]),
        "depth": int(p["depth"]),
        "reliability": _code("reliability", p["reliability"]),
        "durability": _code("durability", p["durability"]),
        "deadline": _duration(p["deadline_ns"]),
        "lifespan": _duration(p["lifespan_ns"]),
        "liveliness": _code("liveliness", p["liveliness"]),
        "liveliness_lease_duration": _duration(p["liveliness_lease_duration_ns"]),
        "avoid_ros_namespace_conventions": bool(p["avoid_ros_namespace_conventions"]),
    } for p in profiles]
    return yaml.safe_dump(entries, sort_keys=False, default_flow_style=False).rstrip("\n")
