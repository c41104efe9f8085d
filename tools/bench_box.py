"""Minimum-volume bounding box benchmark: milliseconds per rock on the hulls the pipeline meets.

    make bench            (or .venv/bin/python tools/bench_box.py [--rocks 10] [--seed 0])

Two inputs per library rock: its mesh's vertices (the truth of every dataset) and a
completed-cloud stand-in, 2,048 points sampled on its surface with 1 mm noise (what
shape_completion measures). Prints the hull sizes, the time per rock (median, 90th
percentile, max), the subset rounds taken, and how much larger Open3D's MINIMAL_JYLANKI box
is on the same inputs (why agg_core.bounding_box is hand-written).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import open3d as o3d
from agg_capture.core.particles import generate_library
from agg_core.bounding_box import _certified_axes, minimum_volume_box
from scipy.spatial import ConvexHull


def _open3d_volume(points: np.ndarray) -> float:
    box = o3d.t.geometry.OrientedBoundingBox.create_from_points(
        o3d.core.Tensor(np.ascontiguousarray(points)), method=o3d.t.geometry.MINIMAL_JYLANKI)
    rotation = box.rotation.numpy().astype(np.float64)
    left, _, right = np.linalg.svd(rotation)            # Open3D returns float32: re-orthonormalise
    return float(np.prod(np.ptp(points @ (left @ right), axis=0)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rocks", type=int, default=10, help="rocks per category (RR3, RR5, ballast)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    library = generate_library({"RR3": args.rocks, "RR5": args.rocks, "ballast": args.rocks}, seed=args.seed)
    rng = np.random.default_rng(args.seed)
    o3d.utility.random.seed(args.seed)
    inputs = {"mesh vertices": [], "completed cloud (2048 pts)": []}
    for particle in library:
        inputs["mesh vertices"].append(particle.vertices)
        mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(particle.vertices),
                                         o3d.utility.Vector3iVector(particle.faces))
        cloud = np.asarray(mesh.sample_points_uniformly(2048).points)
        inputs["completed cloud (2048 pts)"].append(cloud + rng.normal(scale=0.001, size=cloud.shape))
    print(f"machine: {os.cpu_count()} cores; {len(library)} library rocks (seed {args.seed})")
    for name, clouds in inputs.items():
        hull_sizes, times, rounds, open3d_excess = [], [], [], []
        for points in clouds:
            started = time.perf_counter()
            box = minimum_volume_box(points)
            times.append(1e3 * (time.perf_counter() - started))
            vertices = points[ConvexHull(points).vertices]
            hull_sizes.append(len(vertices))
            rounds.append(_certified_axes(vertices - vertices.mean(axis=0))[1])
            open3d_excess.append(100 * (_open3d_volume(points) / box.volume - 1))
        times = np.array(times)
        print(f"{name}: hull {int(np.median(hull_sizes))} vertices (median, {min(hull_sizes)}-{max(hull_sizes)}); "
              f"{np.median(times):.0f} ms per rock (p90 {np.percentile(times, 90):.0f}, max {times.max():.0f}); "
              f"subset rounds {int(np.median(rounds))} (max {max(rounds)}); Open3D MINIMAL_JYLANKI box "
              f"+{np.median(open3d_excess):.3f}% (median), +{max(open3d_excess):.2f}% (max) larger")


if __name__ == "__main__":
    main()
