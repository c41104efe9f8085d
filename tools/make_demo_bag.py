"""Write bags/sensor_smoke: a small, deterministic camera + LiDAR recording for the demo
and the replay tests of the graph that exists so far.

    .venv/bin/python tools/make_demo_bag.py [--out bags/sensor_smoke]

Content (SI units, stamps from 1.7e9 s): 30 frames at 10 Hz of
  /rig/camera/image_raw    sensor_msgs/Image rgb8 320x240: a moving test pattern
  /rig/camera/camera_info  sensor_msgs/CameraInfo: fx = fy = 300 px, principal point at the centre
  /rig/lidar/points        sensor_msgs/PointCloud2: 5,000 points of a 2 m x 1 m belt plane at z = 0
                           with seeded range noise (sigma 2 mm), x, y, z float32 + intensity float32
Test patterns, not rocks: the simulated aggregate world (agg_capture) replaces them.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import numpy as np
from agg_ros.convert import (
    CameraIntrinsics,
    intrinsics_to_camera_info,
    make_header,
    numpy_to_image,
    xyz_to_pointcloud2,
)
from agg_tools.bag import BagWriter, message_definition
from agg_tools.bag.qos import RELIABLE_VOLATILE
from rclpy.serialization import serialize_message

SENSOR_QOS = [RELIABLE_VOLATILE]


def pattern(index: int, width: int = 320, height: int = 240) -> np.ndarray:
    y, x = np.mgrid[0:height, 0:width]
    shift = index * 4
    image = np.zeros((height, width, 3), np.uint8)
    image[..., 0] = ((x + shift) * 255 // width) % 256
    image[..., 1] = (y * 255 // height).astype(np.uint8)
    image[..., 2] = np.where(((x + shift) // 20 + y // 20) % 2 == 0, 200, 40)
    return image


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "bags" / "sensor_smoke"))
    parser.add_argument("--frames", type=int, default=30)
    args = parser.parse_args()
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    rng = np.random.default_rng(7)
    intrinsics = CameraIntrinsics(320, 240, np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]]),
                                  np.zeros(5), "plumb_bob")
    start_ns = 1_700_000_000_000_000_000
    topics = {"/rig/camera/image_raw": "sensor_msgs/msg/Image",
              "/rig/camera/camera_info": "sensor_msgs/msg/CameraInfo",
              "/rig/lidar/points": "sensor_msgs/msg/PointCloud2"}
    with BagWriter(out, compression="zstd") as writer:
        for topic, type_name in topics.items():
            writer.add_topic(topic, type_name, message_definition(type_name), SENSOR_QOS)
        for index in range(args.frames):
            stamp = start_ns + index * 100_000_000
            camera_header = make_header("camera", stamp)
            writer.write("/rig/camera/image_raw", stamp, serialize_message(numpy_to_image(pattern(index), "rgb8", camera_header)))
            writer.write("/rig/camera/camera_info", stamp, serialize_message(intrinsics_to_camera_info(intrinsics, camera_header)))
            xy = rng.uniform([-1.0, -0.5], [1.0, 0.5], size=(5_000, 2))
            z = rng.normal(0.0, 0.002, size=(5_000, 1))
            xyz = np.hstack([xy, z]).astype(np.float32)
            intensity = rng.uniform(0, 1, size=5_000).astype(np.float32)
            writer.write("/rig/lidar/points", stamp + 1,
                         serialize_message(xyz_to_pointcloud2(xyz, make_header("lidar", stamp), intensity=intensity)))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
