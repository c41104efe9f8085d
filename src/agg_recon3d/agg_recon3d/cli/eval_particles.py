"""Complete particle models the seed's way (ch. 6) on simulated turntable captures: each rock
photographed all round on one side, turned over and photographed again; every side
reconstructed (SfM with foreground masks, scale from the four corner labels, the table
removed), the sides stitched by robust registration, meshed and measured against the rock's
true morphology.

    agg eval particles --rocks 3 --seed 4

The foreground masks are the renders' true rock masks (the seed uses a U^2-Net detector).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from agg_core.errors import UsageError

HELP = "two-side particle models from simulated turntable captures against the true rocks"

INDICES = ("volume_m3", "equivalent_spherical_diameter_m", "longest_dimension_m", "intermediate_dimension_m",
           "shortest_dimension_m", "surface_area_m2")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rocks", type=int, default=3)
    parser.add_argument("--category", default="RR3")
    parser.add_argument("--seed", type=int, default=4)
    parser.add_argument("--views", type=int, default=20, help="photos per side")
    parser.add_argument("--width", type=int, default=1024)
    parser.add_argument("--height", type=int, default=768)


def run(args: argparse.Namespace) -> int:
    import cv2
    from agg_capture.core.datasets import turntable_capture
    from agg_capture.core.particles import generate_library

    from agg_recon3d.core.dense import DenseConfig
    from agg_recon3d.core.markers import MarkerConfig
    from agg_recon3d.core.particle_model import build_particle_model
    from agg_recon3d.core.reconstruction import ReconstructionConfig, reconstruct
    from agg_recon3d.core.sfm import SfmView

    if args.rocks < 1 or args.views < 3:
        raise UsageError("--rocks must be at least 1 and --views at least 3")
    config = ReconstructionConfig(dense=DenseConfig(scale=1.0), voxel_m=0.001, remove_ground=True,
                                  ground_distance_m=0.002, ground_height_m=0.002,
                                  markers=MarkerConfig(layout="turntable", turntable_side_m=0.30))
    print(f"{'rock':10} {'side':>4} {'reg':>6} {'scale res %':>11} {'points':>8}   "
          + " ".join(f"{name.split('_')[0][:7]:>8}" for name in INDICES) + "   (errors %)")
    errors = []
    for particle in generate_library({args.category: args.rocks}, seed=args.seed):
        started = time.perf_counter()
        sides = []
        for side in (0, 1):
            capture = turntable_capture(particle, side, args.seed, views=args.views, width=args.width, height=args.height)
            views = []
            for index, (camera, output) in enumerate(zip(capture.cameras, capture.renders)):
                mask = cv2.dilate((output["instance"] == 1).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
                views.append(SfmView(f"side{side}_{index:02d}", output["rgb"], camera.k, mask=mask, stamp_ns=index))
            result = reconstruct(views, config)
            print(f"{particle.particle_id:10} {side:4d} {result.report['registered']:3d}/{len(views):<2d} "
                  f"{100 * result.scale_residual:11.3f} {len(result.xyz):8d}   {result.message if not result.ok else ''}")
            if result.ok:
                sides.append(result.xyz)
        if len(sides) < 2:
            print(f"{particle.particle_id:10} no model: a side failed")
            continue
        model = build_particle_model(sides)
        if not model.ok:
            print(f"{particle.particle_id:10} no model: {model.message}")
            continue
        truth = particle.morphology.as_dict()
        estimate = model.morphology.as_dict()
        row = [100 * (estimate[name] / truth[name] - 1) for name in INDICES]
        errors.append(row)
        print(f"{particle.particle_id:10} {'both':>4} {'':>6} {'':>11} {len(model.points):8d}   "
              + " ".join(f"{e:+8.2f}" for e in row) + f"   ({time.perf_counter() - started:.0f} s; {model.message})")
    if errors:
        table = np.abs(np.array(errors))
        print(f"MAPE over {len(errors)} of {args.rocks} rocks: "
              + ", ".join(f"{name} {value:.2f}%" for name, value in zip(INDICES, table.mean(axis=0))))
    return 0 if len(errors) == args.rocks else 9     # ExitCode.NO_RESULT: some rock gave no model
