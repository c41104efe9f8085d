"""Stockpile-photo benchmark: seconds per image for each segmenter with its committed
weights, and for the whole per-photo analysis (segmentation, ball, morphology, gradations).

    make bench            (or .venv/bin/python tools/bench_seg2d.py [--width 1024 --height 768])

The photos are the bundled stockpile bag's, resized to the benchmark size. Target: at most
1 s per 1024 x 768 image on a 2-core machine.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np
from agg_ros.convert import image_to_rgb
from agg_segment2d.core.stockpile_photo import analyse_photo
from agg_segment2d.models.registry import SEGMENTERS, default_weights, make_segmenter
from agg_tools.testing import read_bag_messages

BAG = Path(__file__).resolve().parents[1] / "bags" / "sim_stockpile_photos"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=int, default=1024)
    parser.add_argument("--height", type=int, default=768)
    parser.add_argument("--passes", type=int, default=2)
    args = parser.parse_args()
    photos = [cv2.resize(image_to_rgb(m), (args.width, args.height), interpolation=cv2.INTER_LINEAR)
              for m in read_bag_messages(BAG, ["/camera/image_raw"]).of("/camera/image_raw")]
    print(f"== stockpile photos: {len(photos)} photos at {args.width}x{args.height}, {args.passes} passes")
    # the U-Net also with its optional mirrored second pass (flip_average) and on torch alone
    # (its runtime where ONNX Runtime is not installed)
    extra = [("unet+flip", "unet", {"flip_average": True}), ("unet/torch", "unet", {"runtime": "torch"}),
             ("unet+flip/torch", "unet", {"flip_average": True, "runtime": "torch"})]
    for label, model, options in [(m, m, {}) for m in SEGMENTERS] + extra:
        weights = default_weights(model)
        if weights is not None and not weights.is_file():
            print(f"  {label:15s} no committed weights ({weights.name})")
            continue
        segmenter = make_segmenter(model, **options)
        segmenter.segment(photos[0])                                  # warm-up (allocations, threads)
        segment_s, analyse_s = [], []
        for _ in range(args.passes):
            for photo in photos:
                started = time.perf_counter()
                segmenter.segment(photo)
                segment_s.append(time.perf_counter() - started)
                started = time.perf_counter()
                analyse_photo(photo, segmenter)
                analyse_s.append(time.perf_counter() - started)
        print(f"  {label:15s} segment {np.median(segment_s):.3f} s/image (p95 {np.percentile(segment_s, 95):.3f}); "
              f"whole analysis {np.median(analyse_s):.3f} s/image (p95 {np.percentile(analyse_s, 95):.3f})")


if __name__ == "__main__":
    main()
