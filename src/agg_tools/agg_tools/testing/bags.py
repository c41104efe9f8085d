"""Deterministic sensor bags for replay tests and benchmarks (Images, PointCloud2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agg_tools.bag import BagWriter, message_definition
from agg_tools.bag.qos import RELIABLE_VOLATILE

__all__ = ["write_cloud_bag", "write_image_bag"]

_RELIABLE_SENSOR_QOS = [RELIABLE_VOLATILE]


def _write_sensor_bag(path: Path, topic: str, type_name: str, count: int, rate_hz: float, start_ns: int,
                      make_message) -> Path:
    """`count` messages of make_message(index, stamp_ns), one every 1/rate_hz, stamped alike."""
    from rclpy.serialization import serialize_message

    period_ns = int(1e9 / rate_hz)
    with BagWriter(path) as writer:
        writer.add_topic(topic, type_name, message_definition(type_name), _RELIABLE_SENSOR_QOS)
        for index in range(count):
            stamp = start_ns + index * period_ns
            writer.write(topic, stamp, serialize_message(make_message(index, stamp)))
    return path


def write_image_bag(path: Path, *, count: int, width: int = 640, height: int = 480, rate_hz: float = 30.0,
                    topic: str = "/camera/image_raw", frame_id: str = "camera", seed: int = 0,
                    start_ns: int = 1_700_000_000_000_000_000) -> Path:
    """`count` rgb8 images of seeded noise; frame i has stamp start + i/rate."""
    from agg_ros.convert import make_header, numpy_to_image

    rng = np.random.default_rng(seed)

    def image(_index: int, stamp: int):
        pixels = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
        return numpy_to_image(pixels, "rgb8", make_header(frame_id, stamp))

    return _write_sensor_bag(path, topic, "sensor_msgs/msg/Image", count, rate_hz, start_ns, image)


def write_cloud_bag(path: Path, *, count: int, points: int = 100_000, rate_hz: float = 10.0,
                    topic: str = "/lidar/points", frame_id: str = "lidar", seed: int = 0,
                    start_ns: int = 1_700_000_000_000_000_000) -> Path:
    """`count` xyz float32 clouds of seeded points (metres); cloud i has stamp start + i/rate."""
    from agg_ros.convert import make_header, xyz_to_pointcloud2

    rng = np.random.default_rng(seed)

    def cloud(_index: int, stamp: int):
        xyz = rng.uniform(-5.0, 5.0, size=(points, 3)).astype(np.float32)
        return xyz_to_pointcloud2(xyz, make_header(frame_id, stamp))

    return _write_sensor_bag(path, topic, "sensor_msgs/msg/PointCloud2", count, rate_hz, start_ns, cloud)
