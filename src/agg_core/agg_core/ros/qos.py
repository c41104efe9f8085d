"""QoS profiles of the graph, and conversion from the profiles recorded in bags."""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from agg_core.bag.qos import QosDict

__all__ = [
    "ONE_SHOT_QOS",
    "playback_qos",
    "RESULT_QOS",
    "SENSOR_QOS",
    "qos_from_dict",
    "qos_to_dict",
    "sensor_input_qos",
    "subscription_qos_for",
]

#: Sensor inputs: best effort, small keep-last queue, so stale frames are dropped, not queued.
SENSOR_QOS = QoSProfile(depth=5, history=qos_profile_sensor_data.history,
                        reliability=qos_profile_sensor_data.reliability,
                        durability=qos_profile_sensor_data.durability)
#: Per-frame results: reliable, depth 10.
RESULT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: Inputs from other nodes of a graph are RESULT_QOS; sensor inputs take sensor_input_qos.


def sensor_input_qos(best_effort: bool, depth: int = 10) -> QoSProfile:
    """A node's subscription to a sensor stream: best effort (SENSOR_QOS, as most drivers
    publish) when asked, else reliable with this keep-last depth."""
    return SENSOR_QOS if best_effort else QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


#: One-shot products (reports, models): reliable and latched for late joiners.
ONE_SHOT_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)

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


def subscription_qos_for(offered: list[QoSProfile], *, depth: int = 10, keep_all: bool = False) -> QoSProfile:
    """A subscription profile compatible with every offered publisher profile and as strong as
    they allow: reliable if all offer reliable, transient local if all offer it."""
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
