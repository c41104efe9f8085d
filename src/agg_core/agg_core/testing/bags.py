"""Deterministic sensor bags for replay tests and benchmarks (Images, PointCloud2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agg_core.bag import BagWriter, message_definition
from agg_core.bag.qos import RELIABLE_VOLATILE

__all__ = ["write_cloud_bag", "write_image_bag"]

_RELIABLE_SENSOR_QOS = [RELIABLE_VOLATILE]


def write_image_bag(path: Path, *, count: int, width: int = 640, height: int = 480, rate_hz: float = 30.0,
                    topic: str = "/camera/image_raw", frame_id: str = "camera", seed: int = 0,
                    start_ns: int = 1_700_000_000_000_000_000) -> Path:
    """`count` rgb8 images of seeded noise; frame i has stamp start + i/rate."""
    from rclpy.serialization import serialize_message

    from agg_core.ros.convert import make_header, numpy_to_image

    rng = np.random.default_rng(seed)
    period_ns = int(1e9 / rate_hz)
    with BagWriter(path) as writer:
        writer.add_topic(topic, "sensor_msgs/msg/Image", message_definition("sensor_msgs/msg/Image"),
                         _RELIABLE_SENSOR_QOS)
        for index in range(count):
            stamp = start_ns + index * period_ns
            pixels = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
            message = numpy_to_image(pixels, "rgb8", make_header(frame_id, stamp))
            writer.write(topic, stamp, serialize_message(message))
    return path


def write_cloud_bag(path: Path, *, count: int, points: int = 100_000, rate_hz: float = 10.0,
                    topic: str = "/lidar/points", frame_id: str = "lidar", seed: int = 0,
                    start_ns: int = 1_700_000_000_000_000_000) -> Path:
    """`count` xyz float32 clouds of seeded points (metres); cloud i has stamp start + i/rate."""
    from rclpy.serialization import serialize_message

    from agg_core.ros.convert import make_header, xyz_to_pointcloud2

    rng = np.random.default_rng(seed)
    period_ns = int(1e9 / rate_hz)
    with BagWriter(path) as writer:
        writer.add_topic(topic, "sensor_msgs/msg/PointCloud2", message_definition("sensor_msgs/msg/PointCloud2"),
                         _RELIABLE_SENSOR_QOS)
        for index in range(count):
            stamp = start_ns + index * period_ns
            xyz = rng.uniform(-5.0, 5.0, size=(points, 3)).astype(np.float32)
            message = xyz_to_pointcloud2(xyz, make_header(frame_id, stamp))
            writer.write(topic, stamp, serialize_message(message))
    return path
