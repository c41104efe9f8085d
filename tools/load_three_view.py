"""Sustained load on the three_view node: triplets at the sensor rate for a set time.

    .venv/bin/python tools/load_three_view.py --duration 600 --rate 10 --width 1280 --height 960
    (make bench runs it for 10 minutes; the CI test for 20 s)

Starts the node (a subprocess in its own ROS domain), publishes a calibration triplet, then
rock triplets from the bundled conveyor bag, upscaled to the given size (1280 x 960, 1.2 MP, keeps the 4:3 of the bag),
at `rate` Hz with fresh stamps, and listens to particle_volume and /diagnostics. Prints one
JSON line: triplets sent, measured, dropped by policy, diagnosed; the accounting check
(every image answered, diagnosed or dropped); latency from publish to result (median, p95,
max); the node's resident memory after warm-up and at the end, and its growth.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
VIEWS = ("top", "front", "side")




def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=float, default=600.0, help="seconds of load")
    parser.add_argument("--rate", type=float, default=10.0, help="triplets per second")
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=960)
    parser.add_argument("--queue-depth", type=int, default=2)
    parser.add_argument("--warmup", type=float, default=None, help="seconds before the memory baseline (default: a third)")
    args = parser.parse_args()

    from agg_ros.convert import image_to_numpy, make_header, numpy_to_image, stamp_to_ns
    from agg_tools.testing import read_bag_messages
    from agg_tools.testing.process import memory_report, resident_kib
    from agg_tools.testing.replay import isolated_ros_environment

    env = isolated_ros_environment()
    os.environ.update(env)
    import rclpy
    from agg_tools.cli.api import CliNode
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Image

    from agg_msgs.msg import ParticleVolume

    bag = read_bag_messages(REPO / "bags" / "sim_conveyor")
    frames = [[cv2.resize(image_to_numpy(bag.of(f"/conveyor/{v}/image_raw")[k]), (args.width, args.height),
                          interpolation=cv2.INTER_LINEAR) for v in VIEWS] for k in range(4)]
    node_process = subprocess.Popen(
        [sys.executable, "-m", "agg_recon3d.ros.three_view_node", "--ros-args", "-r", "__ns:=/conveyor",
         "-p", f"queue_depth:={args.queue_depth}", "-p", "timeout_s:=1.0"],
        env={**os.environ, **env}, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    log_lines: list[str] = []
    threading.Thread(target=lambda: log_lines.extend(node_process.stdout), daemon=True).start()
    results: dict[int, float] = {}
    counters: dict[str, int] = {}
    sent: dict[int, float] = {}
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    try:
        with CliNode("load_three_view") as cli:
            publishers = {v: cli.node.create_publisher(Image, f"/conveyor/{v}/image_raw", qos) for v in VIEWS}

            def on_volume(message):
                results[stamp_to_ns(message.header.stamp)] = time.monotonic()

            def on_diagnostics(message):
                for status in message.status:
                    if status.name.endswith("three_view: counters"):
                        counters.update({kv.key: int(kv.value) for kv in status.values})

            cli.node.create_subscription(ParticleVolume, "/conveyor/particle_volume", on_volume, 100)
            cli.node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 100)
            deadline = time.monotonic() + 60
            while any(p.get_subscription_count() == 0 for p in publishers.values()) and time.monotonic() < deadline:
                cli.spin_for(0.1)
            messages = [[numpy_to_image(image, "rgb8") for image in triplet] for triplet in frames]

            def publish(triplet: list, stamp_ns: int) -> None:
                for view, message in zip(VIEWS, triplet):
                    message.header = make_header(f"{view}_optical", stamp_ns)
                    publishers[view].publish(message)
                sent[stamp_ns] = time.monotonic()

            stamp = time.time_ns()
            publish(messages[0], stamp)                       # the calibration ball
            cli.spin_for(2.0)
            rss, start = [], time.monotonic()
            warmup = args.duration / 3 if args.warmup is None else args.warmup
            warm_index = None
            period = 1.0 / args.rate
            index = 0
            next_due = time.monotonic()
            while time.monotonic() - start < args.duration:
                stamp += int(period * 1e9)
                publish(messages[1 + index % 3], stamp)
                index += 1
                next_due += period
                while time.monotonic() < next_due:
                    cli.spin_for(min(0.02, max(next_due - time.monotonic(), 0)))
                # warm once the node has measured a few rocks too: on a loaded machine the
                # first measurements (and their allocations) can come after the warm-up time
                if warm_index is None and time.monotonic() - start >= warmup and len(results) >= 5:
                    warm_index = len(rss)
                rss.append(resident_kib(node_process.pid))
            cli.spin_for(6.0)                                 # the queue drains, the counters update
    finally:
        node_process.terminate()
        node_process.wait(timeout=20)
        if rclpy.ok():
            rclpy.try_shutdown()
    latencies = sorted(results[s] - sent[s] for s in results if s in sent)
    images_sent = 3 * len(sent)
    accounted = counters.get("answered", 0) + counters.get("diagnosed", 0) + counters.get("dropped", 0)
    report = {
        "duration_s": args.duration, "rate_hz": args.rate, "image": f"{args.width}x{args.height}",
        "triplets_sent": len(sent), "measured": len(results), "counters": counters,
        "accounted": accounted == images_sent == counters.get("received", -1),
        "latency_s": {"median": float(np.median(latencies)) if latencies else None,
                      "p95": float(np.percentile(latencies, 95)) if latencies else None,
                      "max": float(max(latencies)) if latencies else None},
        **memory_report(rss, warm_index),
    }
    print(json.dumps(report))
    if not report["accounted"] or not results:
        print("node log:\n" + "".join(log_lines[:8] + ["...\n"] + log_lines[-8:]), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
