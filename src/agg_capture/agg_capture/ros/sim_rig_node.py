"""sim_rig: a simulated rig publishing like the real sensors (conveyor three-view cameras,
hand-held or UAV stockpile photos, multi-view LiDAR), with its ground truth as JSON on
`ground_truth` (std_msgs/String, transient local). Topics are relative (namespace and
remap as for a real driver)."""

from __future__ import annotations

import sys
from dataclasses import dataclass

from agg_core.numeric_platform import pin_portable_simd

# A generator: the same world from a seed on every machine, numpy capped at AVX2 as for `agg sim`
# (agg_core.numeric_platform; run_node and the node's own imports bring numpy in after this).
pin_portable_simd()

from agg_core.errors import UsageError  # noqa: E402
from agg_core.jsonio import dumps_json  # noqa: E402
from agg_ros.node import GuardedNode, run_node  # noqa: E402
from agg_ros.params import declare_dataclass_parameters  # noqa: E402
from agg_ros.qos import ONE_SHOT_QOS, RESULT_QOS, SENSOR_QOS  # noqa: E402
from agg_ros.tf import STATIC_BROADCAST_QOS  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from agg_capture.ros.sim_messages import RIGS, rig_recording  # noqa: E402


@dataclass(frozen=True)
class SimRigParameters:
    rig: str = "conveyor"          # conveyor | stockpile | uav | lidar
    seed: int = 0
    rate_hz: float = 2.0           # one recorded stamp group per period
    loop: bool = False
    best_effort: bool = False      # sensor-data QoS instead of reliable


_DESCRIPTIONS = {"rig": f"which rig: {', '.join(RIGS)}", "seed": "world seed (same seed, same world)",
                 "rate_hz": "publication rate of frames", "loop": "start again after the last frame",
                 "best_effort": "publish with sensor-data QoS (best effort) instead of reliable"}


class SimRigNode(GuardedNode):
    def __init__(self) -> None:
        super().__init__("sim_rig")
        self.parameters = declare_dataclass_parameters(self, SimRigParameters, _DESCRIPTIONS)
        p = self.parameters
        if p.rig not in RIGS:
            raise UsageError(f"parameter rig={p.rig!r}: choose one of {', '.join(RIGS)}")
        if p.rate_hz <= 0:
            raise UsageError(f"parameter rate_hz={p.rate_hz}: must be positive")
        self.get_logger().info(f"building the {p.rig} world (seed {p.seed})")
        self.recording = rig_recording(p.rig, p.seed)
        qos = SENSOR_QOS if p.best_effort else RESULT_QOS
        self.rig_publishers = {}
        for topic in self.recording.topics:
            message_type = type(next(m for t, _, m in self.recording.messages if t == topic))
            # /tf_static latched as tf2's static broadcaster does; the sensors as the rig's drivers
            self.rig_publishers[topic] = self.create_publisher(
                message_type, topic, STATIC_BROADCAST_QOS if topic == "/tf_static" else qos)
        truth = self.create_publisher(String, "ground_truth", ONE_SHOT_QOS)
        truth.publish(String(data=dumps_json(self.recording.truth)))
        self.frames = sorted({stamp for _, stamp, _ in self.recording.messages})
        self.next_frame = 0
        self.timer = self.create_timer(1.0 / p.rate_hz, self.publish_frame)
        self.get_logger().info(f"publishing {len(self.frames)} frames on {len(self.rig_publishers)} topics")

    def publish_frame(self) -> None:
        if self.next_frame >= len(self.frames):
            if not self.parameters.loop:
                self.timer.cancel()
                self.get_logger().info("all frames published")
                return
            self.next_frame = 0
        stamp = self.frames[self.next_frame]
        for topic, message_stamp, message in self.recording.messages:
            if message_stamp == stamp:
                self.rig_publishers[topic].publish(message)
        self.next_frame += 1


def main(args=None) -> int:
    return run_node(SimRigNode, sys.argv if args is None else args)
