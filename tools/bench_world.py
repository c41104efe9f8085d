"""Synthetic-world benchmark: one 300-rock pile dropped, settled and scanned by 15 LiDARs.

    make bench            (or .venv/bin/python tools/bench_world.py [--rocks 300] [--seed 0])

Prints the library time, the MuJoCo drop-and-settle time (and whether the pile came to
rest), the LiDAR scan time with rays per second (BVH build counted separately), and the
pile's size. Targets on a 2-core machine: under 60 s per pile, at least 5 M rays/s.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import open3d as o3d
from agg_capture.core.particles import generate_library
from agg_capture.core.sensors import LIDAR_FACES, LidarRig, geometry_from_pile
from agg_capture.core.stockpile import PileConfig, assemble_pile


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rocks", type=int, default=300)
    parser.add_argument("--pool", type=int, default=30, help="library particles the pile draws from")
    parser.add_argument("--category", default="RR3")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    started = time.monotonic()
    pool = generate_library({args.category: args.pool}, seed=args.seed)
    library_s = time.monotonic() - started
    grid_n = 2   # the default narrow spout of a dumped cone (PileConfig.grid_fraction 0.22)
    layers = -(-args.rocks // (grid_n * grid_n))
    config = PileConfig(form="cone", layers=(layers, layers), grid_n=grid_n, max_instances=args.rocks)
    started = time.monotonic()
    scene = assemble_pile(pool, config, np.random.default_rng(args.seed))
    pile_s = time.monotonic() - started
    geometry = geometry_from_pile(scene, faces=LIDAR_FACES)
    rig = LidarRig()
    started = time.monotonic()
    raycasting, _, _ = geometry.build()
    positions, targets = rig.positions(), rig.targets()
    directions = targets[None] - positions[:, None]
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    rays = np.concatenate([np.broadcast_to(positions[:, None], directions.shape), directions], -1)
    rays = o3d.core.Tensor(rays.reshape(-1, 6).astype(np.float32))
    raycasting.cast_rays(rays[:1])          # builds the BVH
    build_s = time.monotonic() - started
    started = time.monotonic()
    hits = raycasting.cast_rays(rays)
    cast_s = time.monotonic() - started
    ids = hits["geometry_ids"].numpy()
    rock_points = int(((ids != o3d.t.geometry.RaycastingScene.INVALID_ID) & (ids > 0)).sum())
    total = library_s + pile_s + build_s + cast_s
    stats = scene.stats
    print(f"machine: {os.cpu_count()} cores")
    print(f"library: {args.pool} {args.category} rocks in {library_s:.1f} s")
    print(f"pile: {stats['instances']} rocks dropped and settled in {pile_s:.1f} s wall ({stats['sim_s']:.1f} s simulated; "
          f"at rest {stats['at_rest']}, max speed {stats['max_speed_m_s'] * 100:.1f} cm/s, max penetration "
          f"{stats['max_penetration_m'] * 1000:.2f} mm, height {stats['pile_height_m']:.2f} m, flank {stats['slope_deg']:.0f} deg)")
    print(f"scan ({LIDAR_FACES}-face meshes): {len(positions)} LiDARs x {len(targets)} rays = {rays.shape[0]} rays: "
          f"BVH {build_s * 1000:.0f} ms, "
          f"cast {cast_s * 1000:.0f} ms = {rays.shape[0] / cast_s / 1e6:.1f} M rays/s "
          f"({rays.shape[0] / (cast_s + build_s) / 1e6:.1f} M rays/s with the BVH build); {rock_points} points on rocks")
    print(f"per pile (drop + settle + scan): {pile_s + build_s + cast_s:.1f} s; with the library {total:.1f} s")


if __name__ == "__main__":
    main()
