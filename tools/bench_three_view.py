"""Three-view rig benchmark: per-triplet latency of segmentation + reconstruction.

    make bench            (or .venv/bin/python tools/bench_three_view.py [--rocks 2] [--width 1024 --height 768])

Renders `rocks` conveyor sessions (a calibration triplet and three orientations each) at
the given size, then times ThreeViewRig.analyse on every triplet, several passes, and
prints the median and 95th percentile per triplet and the split between segmentation and
reconstruction. Target: under 0.5 s per triplet at 1024 x 768 on a 2-core machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from agg_capture.core.conveyor import ConveyorRig, image_rock
from agg_capture.core.particles import generate_library
from agg_recon3d.core.three_view import reconstruct
from agg_recon3d.core.three_view_rig import ThreeViewRig
from agg_segment2d.core.colour import segment_colour

VIEWS = ("top", "front", "side")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rocks", type=int, default=2)
    parser.add_argument("--width", type=int, default=1024)
    parser.add_argument("--height", type=int, default=768)
    parser.add_argument("--passes", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rig = ConveyorRig(width=args.width, height=args.height)
    sessions = [image_rock(p, rig, np.random.default_rng([args.seed, i]))
                for i, p in enumerate(generate_library({"RR3": args.rocks}, seed=args.seed))]
    triplet_s, segment_s, reconstruct_s = [], [], []
    for _ in range(args.passes):
        for session in sessions:
            analyser = ThreeViewRig()
            analyser.analyse(dict(zip(VIEWS, session.calibration.rgb)))
            for triplet in session.triplets:
                images = dict(zip(VIEWS, triplet.rgb))
                started = time.perf_counter()
                outcome = analyser.analyse(images)
                triplet_s.append(time.perf_counter() - started)
                started = time.perf_counter()
                for image in images.values():
                    segment_colour(image)
                segment_s.append(time.perf_counter() - started)
                started = time.perf_counter()
                reconstruct(outcome.rock_masks, analyser.calibration, analyser.config)
                reconstruct_s.append(time.perf_counter() - started)
    print(f"three-view rig, {args.width}x{args.height}, {len(triplet_s)} triplets "
          f"({args.rocks} rocks x 3 orientations x {args.passes} passes):")
    print(f"  per triplet (3 views segmented in parallel + reconstruction): median {np.median(triplet_s):.3f} s, "
          f"p95 {np.percentile(triplet_s, 95):.3f} s  (target < 0.5 s)")
    print(f"  segmentation, 3 views one after another: median {np.median(segment_s):.3f} s; "
          f"reconstruction: median {np.median(reconstruct_s):.3f} s")


if __name__ == "__main__":
    main()
