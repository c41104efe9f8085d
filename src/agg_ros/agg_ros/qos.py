"""QoS profiles of the graph: sensor inputs, results, one-shot products, a subscription
matching whatever publishers offer, and the sensor subscription every node uses."""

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
    "SENSOR_QOS_MODES",
    "SensorSubscription",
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


#: How a node subscribes to its sensor streams (its `sensor_qos` parameter).
SENSOR_QOS_MODES = ("auto", "reliable", "best_effort")


def sensor_input_qos(best_effort: bool, depth: int = 10) -> QoSProfile:
    """A subscription profile for a sensor stream: best effort (as most drivers publish) or
    reliable, keep last `depth`."""
    reliability = ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=reliability,
                      durability=DurabilityPolicy.VOLATILE)


class SensorSubscription:
    """A node's subscription to a sensor stream that matches the drivers it meets.

    mode "auto" (the default of every node): reliable while every publisher offers reliable
    (a bag, our rigs: nothing is lost to best effort, which loses fragments of large images
    and clouds), and re-created best effort as soon as a publisher offers best effort only,
    as most camera and LiDAR drivers do with the sensor-data QoS (a reliable subscription
    never matches them: no message would arrive). It stays best effort then; a reliable
    publisher still matches it. "reliable" and "best_effort" fix the choice. A publisher
    whose QoS cannot match (DDS reports it as an incompatible QoS event) is noted on
    /diagnostics with the remedy. Publishers are checked every `check_period_s`; frames a
    best-effort driver sends before the first check are not received.
    """

    def __init__(self, node, msg_type, topic: str, callback, *, mode: str, diagnostics, depth: int = 10,
                 check_period_s: float = 1.0):
        from agg_core.errors import UsageError

        if mode not in SENSOR_QOS_MODES:
            raise UsageError(f"parameter sensor_qos={mode!r}: choose {', '.join(SENSOR_QOS_MODES)}")
        self.node, self.msg_type, self.callback = node, msg_type, callback
        self.topic, self.mode, self.depth, self.diagnostics = topic, mode, depth, diagnostics
        self.best_effort = mode == "best_effort"
        self.subscription = self._create()
        self.resolved_topic = self.subscription.topic_name
        self._timer = node.create_timer(check_period_s, self.adapt) if mode == "auto" else None

    def _create(self):
        from rclpy.event_handler import SubscriptionEventCallbacks

        events = SubscriptionEventCallbacks(incompatible_qos=self._on_incompatible)
        return self.node.create_subscription(self.msg_type, self.topic, self.callback,
                                             sensor_input_qos(self.best_effort, self.depth), event_callbacks=events)

    @property
    def qos(self) -> QoSProfile:
        return self.subscription.qos_profile

    def adapt(self) -> None:
        """Switch to best effort when a publisher offers only that (mode auto)."""
        if self.best_effort:
            if self._timer is not None:
                self._timer.cancel()
            return
        publishers = self.node.get_publishers_info_by_topic(self.resolved_topic)
        best_effort = [p for p in publishers if p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT]
        if not best_effort:
            return
        self.node.destroy_subscription(self.subscription)
        self.best_effort = True
        self.subscription = self._create()
        names = ", ".join(sorted({f"{p.node_namespace.rstrip('/')}/{p.node_name}" for p in best_effort}))
        self.diagnostics.note(self.topic, f"publisher {names} offers best effort: subscribed best effort (sensor_qos "
                              "auto; set sensor_qos reliable to refuse such publishers)")

    def _on_incompatible(self, event) -> None:
        try:
            policy = getattr(event.last_policy_kind, "name", str(event.last_policy_kind))
            if self.mode == "auto" and not self.best_effort:
                self.adapt()
                if self.best_effort:
                    return
            self.diagnostics.note(self.topic, f"a publisher offers a QoS this subscription cannot match ({policy}, "
                                  f"{event.total_count} so far): none of its messages arrive; set this node's "
                                  "sensor_qos to auto or best_effort, or the publisher's reliability to reliable")
        except Exception as error:  # noqa: BLE001 - an event callback must not end the node
            self.node.get_logger().error(f"{self.topic}: incompatible-QoS event not handled: {error!r}")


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
