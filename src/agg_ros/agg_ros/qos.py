"""QoS profiles of the graph: sensor inputs, results, one-shot products, and a subscription
matching whatever publishers offer."""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

__all__ = [
    "ONE_SHOT_QOS",
    "RESULT_QOS",
    "SENSOR_QOS",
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
