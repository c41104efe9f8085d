"""Multi-view reconstruction benchmark: one simulated orbit of 40 images of 1600x1200 (two
heights, an RR3 pile with the three field markers) reconstructed end to end: SfM, marker
scale, dense stereo, fusion. Prints the time of each stage and the evaluation against the
orbit's true surfaces. Target: at most 10 minutes on a 2-core machine.

    make bench            (or .venv/bin/python tools/bench_multiview.py [--images 40 --width 1600 --height 1200])
"""

from __future__ import annotations

import argparse
import os
import platform
import time

from agg_capture.core.datasets import orbit_capture
from agg_eval.recon import evaluate_reconstruction, marker_config_from_truth
from agg_recon3d.core.dense import DenseConfig
from agg_recon3d.core.reconstruction import ReconstructionConfig, reconstruct
from agg_recon3d.core.sfm import SfmView


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--images", type=int, default=40)
    parser.add_argument("--width", type=int, default=1600)
    parser.add_argument("--height", type=int, default=1200)
    parser.add_argument("--dense-scale", type=float, default=0.5)
    parser.add_argument("--seed", type=int, default=21)
    args = parser.parse_args()
    started = time.perf_counter()
    capture = orbit_capture(args.seed, images=args.images, width=args.width, height=args.height)
    machine = f"{os.cpu_count()} cores, {platform.processor() or platform.machine()}"
    print(f"== multi-view reconstruction: {args.images} images {args.width}x{args.height} of an RR3 pile "
          f"(rendered in {time.perf_counter() - started:.0f} s, not timed); {machine}")
    views = [SfmView(c.name, o["rgb"], c.k) for c, o in zip(capture.cameras, capture.renders)]
    truth = capture.truth()
    config = ReconstructionConfig(dense=DenseConfig(scale=args.dense_scale), markers=marker_config_from_truth(truth))
    started = time.perf_counter()
    result = reconstruct(views, config)
    seconds = time.perf_counter() - started
    timings = result.report["timings"]
    print(f"  total {seconds:.0f} s (target 600 s): SfM {timings['sfm_s']:.0f} s ({result.sfm.matching} matching), "
          f"dense + fusion {timings.get('dense_s', float('nan')):.0f} s; {result.message}")
    row = evaluate_reconstruction(result, truth, capture.surface_mesh(), capture.visible_surface())
    print(f"  registered {row['registered']}/{row['images']}, reprojection {row['reprojection_error_px']:.2f} px, "
          f"scale error {row.get('scale_error_pct', float('nan')):+.3f}%, surface error median "
          f"{row.get('surface_error_median_mm', float('nan')):.2f} mm, p95 {row.get('surface_error_p95_mm', float('nan')):.2f} mm, "
          f"completeness {row.get('completeness_5mm_pct', float('nan')):.1f}% (5 mm) / "
          f"{row.get('completeness_10mm_pct', float('nan')):.1f}% (10 mm), {row['points']:,} points")


if __name__ == "__main__":
    main()
