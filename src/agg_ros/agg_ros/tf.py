"""tf2 on the wire: /tf and /tf_static into agg_core.frames.TransformTree, inputs held until
their transform arrives, and the static transforms a rig publishes.

The QoS profiles are tf2_ros's (Jazzy): /tf reliable, volatile, keep last 100; /tf_static
reliable, transient local, keep last 100 for listeners and 1 for a broadcaster, so a node
started late still receives every static transform, as with tf2_ros.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from agg_core.frames import StampedTransform, TransformError, TransformTree
from geometry_msgs.msg import TransformStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from scipy.spatial.transform import Rotation
from tf2_msgs.msg import TFMessage

from agg_ros.convert import make_header, stamp_to_ns

__all__ = ["DYNAMIC_TF_QOS", "STATIC_BROADCAST_QOS", "STATIC_TF_QOS", "FrameTransformer", "TransformListener",
           "message_to_transforms", "static_transforms_message", "transform_stamped"]

DYNAMIC_TF_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)
STATIC_TF_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
STATIC_BROADCAST_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.TRANSIENT_LOCAL)


def message_to_transforms(message: TFMessage) -> list[StampedTransform]:
    out = []
    for t in message.transforms:
        v, q = t.transform.translation, t.transform.rotation
        out.append(StampedTransform(t.header.frame_id, t.child_frame_id, stamp_to_ns(t.header.stamp),
                                    (v.x, v.y, v.z), (q.x, q.y, q.z, q.w)))
    return out


def transform_stamped(parent: str, child: str, matrix: np.ndarray, stamp_ns: int = 0) -> TransformStamped:
    """A TransformStamped mapping `child` points into `parent` by a 4 x 4 matrix."""
    message = TransformStamped(header=make_header(parent, stamp_ns), child_frame_id=child)
    x, y, z, w = Rotation.from_matrix(np.asarray(matrix)[:3, :3]).as_quat()
    message.transform.rotation.x, message.transform.rotation.y = float(x), float(y)
    message.transform.rotation.z, message.transform.rotation.w = float(z), float(w)
    tx, ty, tz = (float(v) for v in np.asarray(matrix)[:3, 3])
    message.transform.translation.x, message.transform.translation.y, message.transform.translation.z = tx, ty, tz
    return message


def static_transforms_message(transforms: Iterable[TransformStamped]) -> TFMessage:
    return TFMessage(transforms=list(transforms))


class TransformListener:
    """Subscribes /tf and /tf_static into a TransformTree (tf2_ros.TransformListener's job).
    A transform that cannot be used (NaN, zero quaternion, a frame its own parent) is
    noted on the node's diagnostics and the others of the message are kept."""

    def __init__(self, node, tree: TransformTree | None = None, *, diagnostics=None,
                 on_update: Callable[[], None] | None = None, cache_s: float = 10.0) -> None:
        self.tree = tree or TransformTree(cache_s)
        self._node, self._diagnostics, self._on_update = node, diagnostics, on_update
        node.create_subscription(TFMessage, "/tf", lambda m: self._receive(m, False), DYNAMIC_TF_QOS)
        node.create_subscription(TFMessage, "/tf_static", lambda m: self._receive(m, True), STATIC_TF_QOS)

    def _receive(self, message: TFMessage, static: bool) -> None:
        for transform in message_to_transforms(message):
            try:
                self.tree.set_transform(transform, static=static)
            except ValueError as error:
                topic = "/tf_static" if static else "/tf"
                if self._diagnostics is not None:
                    self._diagnostics.note(topic, f"transform left out: {error}")
                else:
                    self._node.get_logger().warning(f"{topic}: transform left out: {error}")
        if self._on_update is not None:
            self._on_update()


@dataclass
class _Held:
    frame: str
    stamp_ns: int
    payload: object
    deliver: Callable[[np.ndarray | None, object], None]
    deadline: float


class FrameTransformer:
    """Brings inputs stamped in a sensor frame into `target_frame`, as tf2's message filter
    does: an input whose transform is there is delivered at once with the 4 x 4 matrix
    (identity when it is already in the target frame, or has no frame and
    `assume_target_for_empty`); one whose transform has not arrived yet is held (at most
    `max_held`, the oldest given up first) and delivered when /tf or /tf_static brings it;
    one still without a transform after `timeout_s` is given up with the reason
    (`on_give_up(payload, reason)`). An empty target frame turns transforms off: every
    input is delivered in its own frame with None."""

    def __init__(self, node, target_frame: str, *, timeout_s: float, on_give_up: Callable[[object, str], None],
                 max_held: int = 32, assume_target_for_empty: bool = True, diagnostics=None) -> None:
        self.target_frame = target_frame.lstrip("/")
        self.timeout_s = timeout_s
        self._on_give_up, self._max_held = on_give_up, max_held
        self._assume_target = assume_target_for_empty
        self._held: list[_Held] = []
        self._lock = threading.Lock()
        self.listener = None
        if self.target_frame:
            self.listener = TransformListener(node, diagnostics=diagnostics, on_update=self._retry)
            node.create_timer(0.05, self._retry)

    @property
    def tree(self) -> TransformTree | None:
        return self.listener.tree if self.listener else None

    def submit(self, frame: str, stamp_ns: int, payload, deliver: Callable[[np.ndarray | None, object], None]) -> None:
        frame = frame.lstrip("/")
        if not self.target_frame:
            deliver(None, payload)
            return
        if frame == self.target_frame or (not frame and self._assume_target):
            deliver(np.eye(4), payload)
            return
        if not frame:
            self._on_give_up(payload, f"no frame_id, and target_frame is {self.target_frame!r}")
            return
        try:
            matrix = self.listener.tree.lookup(self.target_frame, frame, stamp_ns)
        except TransformError:
            given_up = None
            with self._lock:
                self._held.append(_Held(frame, stamp_ns, payload, deliver, time.monotonic() + self.timeout_s))
                if len(self._held) > self._max_held:
                    given_up = self._held.pop(0)
            if given_up is not None:
                self._on_give_up(given_up.payload, f"{len(self._held)} inputs already wait for transforms "
                                                   f"(max_held {self._max_held})")
            return
        deliver(matrix, payload)

    def held(self) -> int:
        with self._lock:
            return len(self._held)

    def _retry(self) -> None:
        now = time.monotonic()
        ready, expired = [], []
        with self._lock:
            keep = []
            for item in self._held:
                try:
                    ready.append((self.listener.tree.lookup(self.target_frame, item.frame, item.stamp_ns), item))
                except TransformError as error:
                    if now >= item.deadline:
                        expired.append((item, str(error)))
                    else:
                        keep.append(item)
            self._held = keep
        for matrix, item in ready:
            item.deliver(matrix, item.payload)
        for item, reason in expired:
            self._on_give_up(item.payload, f"no transform from {item.frame!r} to {self.target_frame!r} at "
                                           f"{item.stamp_ns} ns within {self.timeout_s:g} s: {reason} (publish it on "
                                           "/tf or /tf_static, e.g. the rig's static transforms)")
