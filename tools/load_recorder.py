"""Sustained load on the recorder: PointCloud2 at the LiDAR rate for a set time.

    .venv/bin/python tools/load_recorder.py --duration 600 --rate 10 --points 200000
    (make bench runs it for 10 minutes; the CI test for 15 s)

Starts `agg record` (a subprocess in its own ROS domain) on /lidar/points, publishes 200k-
point xyz clouds (2.4 MB) at `rate` Hz with fresh stamps, stops the recorder, reads the bag
back. Prints one JSON line: clouds sent, recorded, lost, out of order; the recorder's
resident memory after warm-up and at the end, and its growth; the bag's size.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=600.0)
    parser.add_argument("--rate", type=float, default=10.0)
    parser.add_argument("--points", type=int, default=200_000)
    parser.add_argument("--warmup", type=float, default=None, help="seconds before the memory baseline (default: a third)")
    parser.add_argument("--output", type=Path, help="bag folder (default: a temporary one, removed)")
    args = parser.parse_args()

    from agg_tools.bag import BagReader
    from agg_tools.testing.process import memory_report, resident_kib
    from agg_tools.testing.replay import isolated_ros_environment

    env = isolated_ros_environment()
    os.environ.update(env)
    import rclpy
    from agg_ros.convert import make_header, xyz_to_pointcloud2
    from agg_tools.cli.api import CliNode
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import PointCloud2

    scratch = Path(tempfile.mkdtemp(prefix="agg_load_recorder_"))
    output = args.output or scratch / "recorded"
    recorder = subprocess.Popen([sys.executable, "-m", "agg_tools.cli.main", "record", "-o", str(output), "/lidar/points"],
                                env={**os.environ, **env}, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    sent = []
    rss = []
    warm_index = None
    try:
        with CliNode("load_recorder") as cli:
            publisher = cli.node.create_publisher(PointCloud2, "/lidar/points",
                                                  QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
            deadline = time.monotonic() + 60
            while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
                cli.spin_for(0.1)
            cloud = xyz_to_pointcloud2(np.random.default_rng(0).uniform(-20, 20, (args.points, 3)).astype(np.float32))
            period = 1.0 / args.rate
            warmup = args.duration / 3 if args.warmup is None else args.warmup
            start = next_due = time.monotonic()
            while time.monotonic() - start < args.duration:
                stamp = time.time_ns()
                cloud.header = make_header("lidar", stamp)
                publisher.publish(cloud)
                sent.append(stamp)
                next_due += period
                while time.monotonic() < next_due:
                    cli.spin_for(min(0.02, max(next_due - time.monotonic(), 0)))
                if warm_index is None and time.monotonic() - start >= warmup:
                    warm_index = len(rss)
                rss.append(resident_kib(recorder.pid))
            publisher.wait_for_all_acked()
        recorder.send_signal(signal.SIGINT)
        recorder.wait(timeout=120)
    finally:
        if recorder.poll() is None:
            recorder.kill()
        if rclpy.ok():
            rclpy.try_shutdown()
    from rclpy.serialization import deserialize_message

    stamps = []
    for message in BagReader(output).messages():
        header = deserialize_message(message.data, PointCloud2).header
        stamps.append(header.stamp.sec * 1_000_000_000 + header.stamp.nanosec)
    size = sum(p.stat().st_size for p in Path(output).iterdir())
    report = {
        "duration_s": args.duration, "rate_hz": args.rate, "points": args.points,
        "sent": len(sent), "recorded": len(stamps), "lost": len(set(sent) - set(stamps)),
        "out_of_order": int(sum(1 for a, b in zip(stamps, stamps[1:]) if b < a)),
        "recorder_exit": recorder.returncode,
        **memory_report(rss, warm_index),
        "bag_mb": size / 1e6,
    }
    print(json.dumps(report))
    if args.output is None:
        shutil.rmtree(scratch, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
