"""Stockpile-cloud benchmark: seconds per pile scan for each segmenter (committed weights),
the whole `segment_cloud` call (labels carried to every point, oriented boxes).

    make bench            (or .venv/bin/python tools/bench_seg3d.py [--rocks 150 --passes 3])

The scan is one simulated 15-LiDAR RR3 pile (`agg sim piles`, seed 7, about 220k points),
made in a temporary folder first. Target: a 200k-point pile in at most 10 s on a 2-core
machine.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from agg_capture.core.datasets import write_piles
from agg_seg3d.core.stockpile_cloud import segment_cloud
from agg_seg3d.models.registry import SEGMENTERS, default_weights, make_segmenter


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rocks", type=int, default=150)
    parser.add_argument("--passes", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        write_piles(Path(folder), 1, 7, mix="RR3", rocks=args.rocks)
        with np.load(Path(folder) / "scene_0000.npz") as scan:
            xyz = scan["xyz"].astype(np.float64)
    print(f"== stockpile clouds: one RR3 pile of {args.rocks} rocks, {len(xyz):,} points, {args.passes} passes")
    for model in SEGMENTERS:
        weights = default_weights(model)
        if weights is not None and not weights.is_file():
            print(f"  {model:10s} no committed weights ({weights.name})")
            continue
        segmenter = make_segmenter(model)
        segment_cloud(xyz[:20000], segmenter)                        # warm-up (allocations, threads)
        seconds, rocks = [], 0
        for _ in range(args.passes):
            started = time.perf_counter()
            rocks = len(segment_cloud(xyz, segmenter).instances)
            seconds.append(time.perf_counter() - started)
        print(f"  {model:10s} {np.mean(seconds):6.2f} s per pile (max {np.max(seconds):.2f}), {rocks} rocks, "
              f"{len(xyz) / np.mean(seconds) / 1000:.0f}k points/s")


if __name__ == "__main__":
    main()
