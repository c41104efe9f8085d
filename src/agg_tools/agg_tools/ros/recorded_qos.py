"""QoS profiles recorded in bags (rosbag2's `offered_qos_profiles`) to rclpy profiles and
back: what the player offers and the recorder stores."""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from agg_tools.bag.qos import QosDict

__all__ = ["playback_qos", "qos_from_dict", "qos_to_dict"]

_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL,
            "system_default": HistoryPolicy.SYSTEM_DEFAULT}
_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT,
                "system_default": ReliabilityPolicy.SYSTEM_DEFAULT}
_DURABILITY = {"transient_local": DurabilityPolicy.TRANSIENT_LOCAL, "volatile": DurabilityPolicy.VOLATILE,
               "system_default": DurabilityPolicy.SYSTEM_DEFAULT}
_LIVELINESS = {"automatic": LivelinessPolicy.AUTOMATIC, "manual_by_topic": LivelinessPolicy.MANUAL_BY_TOPIC,
               "system_default": LivelinessPolicy.SYSTEM_DEFAULT}
_INFINITE_NS = 0x7FFFFFFFFFFFFFFF


def _duration(ns: int) -> Duration:
    # rmw reports "infinite" as 2^63-1 ns or as sec=2147483647; both mean no limit.
    return Duration(nanoseconds=0) if ns <= 0 or ns >= 2147483647 * 1_000_000_000 else Duration(nanoseconds=ns)


def qos_from_dict(entry: QosDict, *, min_depth: int = 10) -> QoSProfile:
    """rclpy profile for a recorded one. Unknown policies fall back to the ROS defaults."""
    history = _HISTORY.get(entry["history"], HistoryPolicy.KEEP_LAST)
    if history == HistoryPolicy.SYSTEM_DEFAULT:
        history = HistoryPolicy.KEEP_LAST
    return QoSProfile(
        history=history,
        depth=max(int(entry["depth"]), min_depth),
        reliability=_RELIABILITY.get(entry["reliability"], ReliabilityPolicy.RELIABLE),
        durability=_DURABILITY.get(entry["durability"], DurabilityPolicy.VOLATILE),
        liveliness=_LIVELINESS.get(entry["liveliness"], LivelinessPolicy.AUTOMATIC),
        deadline=_duration(entry["deadline_ns"]),
        lifespan=_duration(entry["lifespan_ns"]),
        liveliness_lease_duration=_duration(entry["liveliness_lease_duration_ns"]),
        avoid_ros_namespace_conventions=entry["avoid_ros_namespace_conventions"],
    )


def _ns(duration) -> int:
    ns = int(duration.nanoseconds)
    return 0 if ns >= _INFINITE_NS else ns


def qos_to_dict(profile: QoSProfile) -> QosDict:
    def name(table: dict, value, default: str) -> str:
        for label, policy in table.items():
            if policy == value:
                return label
        return default

    return {
        "history": name(_HISTORY, profile.history, "keep_last"),
        "depth": int(profile.depth),
        "reliability": name(_RELIABILITY, profile.reliability, "reliable"),
        "durability": name(_DURABILITY, profile.durability, "volatile"),
        "liveliness": name(_LIVELINESS, profile.liveliness, "automatic"),
        "deadline_ns": _ns(profile.deadline),
        "lifespan_ns": _ns(profile.lifespan),
        "liveliness_lease_duration_ns": _ns(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def playback_qos(profiles: list[QosDict]) -> QoSProfile:
    """One publisher profile for a topic recorded from several publishers (as rosbag2 does):
    reliable only if all were reliable, transient local only if all were."""
    if not profiles:
        return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    base = dict(profiles[0])
    if any(p["reliability"] == "best_effort" for p in profiles):
        base["reliability"] = "best_effort"
    if any(p["durability"] != "transient_local" for p in profiles):
        base["durability"] = "volatile"
    base["depth"] = max(p["depth"] for p in profiles)
    return qos_from_dict(base)
