"""Stockpile graph benchmark: seconds from a 200k-point scan played into the LiDAR graph
(stockpile_seg3d -> shape_completion, committed weights, the same nodes, parameters and
transport as graphs/lidar_stockpile.yaml) until the completed rocks are published, and the completion
node's share of it.

    make bench            (or .venv/bin/python tools/bench_stockpile.py [--rocks 150 --passes 2 --graph G])

The scan is one simulated 15-LiDAR RR3 pile (`agg sim piles`, seed 7, about 220k points),
made in a temporary folder first. Target: at most 60 s on a 2-core machine.
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

import numpy as np
from agg_capture.core.datasets import write_piles
from agg_core.errors import AggError
from agg_ros.convert import make_header, xyz_to_pointcloud2
from agg_tools.launch.graph import inline_parameters, load_graph
from agg_tools.testing import ReplayHarness, isolated_ros_environment
from agg_tools.testing.bags import _write_sensor_bag

TOPIC = "/lidar/merged/points"
REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rocks", type=int, default=150)
    parser.add_argument("--passes", type=int, default=2)
    parser.add_argument("--graph", type=Path, default=REPO / "graphs" / "lidar_stockpile.yaml",
                        help="the graph whose stockpile_seg3d and shape_completion parameters are benchmarked")
    args = parser.parse_args()
    try:  # before the pile is made: a wrong --graph should not cost its minutes
        shipped_graph = load_graph(args.graph)
        shipped = {executable: inline_parameters(shipped_graph, executable)
                   for executable in ("stockpile_seg3d", "shape_completion")}
    except (AggError, OSError) as error:
        raise SystemExit(f"--graph: {error}") from None
    with tempfile.TemporaryDirectory(prefix="agg-bench-") as folder:
        work = Path(folder)
        write_piles(work / "pile", 1, 7, mix="RR3", rocks=args.rocks)
        with np.load(work / "pile" / "scene_0000.npz") as scan:
            xyz = scan["xyz"].astype(np.float32)
        bag = _write_sensor_bag(work / "scan", TOPIC, "sensor_msgs/msg/PointCloud2", 1, 1.0, 1_700_000_000_000_000_000,
                                lambda _i, stamp: xyz_to_pointcloud2(xyz, make_header("map", stamp)))
        harness = ReplayHarness(work, isolated_ros_environment())
        graph = {"name": "bench_stockpile", "nodes": [
            {"name": "stockpile_seg3d", "package": "agg_seg3d", "executable": "stockpile_seg3d", "namespace": "seg3d",
             "parameters": {**shipped["stockpile_seg3d"], "cloud_topic": TOPIC}},
            {"name": "shape_completion", "package": "agg_complete", "executable": "shape_completion",
             "namespace": "complete", "parameters": {**shipped["shape_completion"], "instances_topic": "/seg3d/instances"}}]}
        print(f"== stockpile graph: one RR3 pile of {args.rocks} rocks, {len(xyz):,} points, {args.passes} passes")
        try:
            launch = harness.launch(graph)
            launch.wait_for_line("completing /seg3d/instances", timeout_s=120.0)
            seconds = []
            for number in range(args.passes):
                started = time.perf_counter()
                code, text = harness.play(bag)
                if code != 0:
                    raise SystemExit(f"agg play failed:\n{text}")
                segmented = launch.wait_for_line(f"{len(xyz)} points,", timeout_s=300.0) if number == 0 else None
                line = _wait_for_nth(launch, "completed, ", number + 1)
                seconds.append(time.perf_counter() - started)
                print(f"  pass {number + 1}: {seconds[-1]:6.1f} s  ({line.strip().split(']')[-1].strip()})")
                if segmented:
                    print(f"          segmentation: {segmented.strip().split(']')[-1].strip()}")
            print(f"  scan -> completed rocks: {np.mean(seconds):.1f} s per pile (max {np.max(seconds):.1f}; target 60 s)")
        finally:
            harness.close()


def _wait_for_nth(process, text: str, count: int, timeout_s: float = 300.0) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        hits = [line for line in list(process.lines) if re.search(re.escape(text), line)]
        if len(hits) >= count:
            return hits[count - 1]
        time.sleep(0.2)
    raise SystemExit(f"no {count}. '{text}' line within {timeout_s:.0f} s")


if __name__ == "__main__":
    main()
