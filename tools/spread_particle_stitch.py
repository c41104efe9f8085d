"""Spread of the two-side particle stitch (agg_recon3d.core.particle_model) over sampling
seeds and numpy's SIMD paths: the figures behind the bounds of
tests/test_particle_model.py::test_two_sides_stitch_into_a_closed_measured_model.

    .venv/bin/python tools/spread_particle_stitch.py --seeds 0 1 2 3 4 5 6 7

Each numpy path runs in its own process (numpy reads NPY_DISABLE_CPU_FEATURES when it is
imported): `avx2` caps the loops at X86_V3 (AVX2, what the suite runs with), `sse` at X86_V2
(SSE4.2; another vector width, as AVX-512 is one); a path this CPU lacks is the same as the
next one down. The rock and the sides are the test fixture's, with the seed in place of 0.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

PATHS = {"avx2": "X86_V4 AVX512_ICL AVX512_SPR", "sse": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"}


def measure(seeds: list[int]) -> None:
    import numpy as np
    import open3d as o3d
    from agg_capture.core.particles import generate_library
    from agg_recon3d.core.particle_model import build_particle_model
    from scipy.spatial.transform import Rotation

    particle = generate_library({"RR3": 1}, seed=4)[0]
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(particle.vertices),
                                     o3d.utility.Vector3iVector(particle.faces))
    mesh.compute_triangle_normals()
    truth = particle.morphology
    for seed in seeds:
        o3d.utility.random.seed(seed)
        cloud = mesh.sample_points_uniformly(30_000, use_triangle_normal=True)
        points, normals = np.asarray(cloud.points), np.asarray(cloud.normals)
        rng = np.random.default_rng(seed)
        top = points[normals[:, 2] > -0.3] + rng.normal(0, 3e-4, (int((normals[:, 2] > -0.3).sum()), 3))
        bottom = points[normals[:, 2] < 0.3]
        turned = Rotation.from_euler("xz", [180, 40], degrees=True).as_matrix()
        bottom = bottom @ turned.T + [0.3, -0.1, 0.02] + rng.normal(0, 3e-4, bottom.shape)
        model = build_particle_model([top, bottom])
        row = {"seed": seed, "ok": model.ok, "fitness": model.fitness[1] if len(model.fitness) > 1 else None,
               "rmse_mm": 1e3 * model.rmse_m[1] if len(model.rmse_m) > 1 else None}
        if model.morphology is not None:
            m = model.morphology
            row.update(volume_pct=100 * (m.volume_m3 / truth.volume_m3 - 1),
                       esd_pct=100 * (m.equivalent_spherical_diameter_m / truth.equivalent_spherical_diameter_m - 1),
                       longest_pct=100 * (m.longest_dimension_m / truth.longest_dimension_m - 1))
        print(json.dumps(row), flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(8)))
    parser.add_argument("--paths", nargs="+", choices=sorted(PATHS), default=sorted(PATHS))
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        measure(args.seeds)
        return 0
    rows = []
    for path in args.paths:
        env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=PATHS[path])
        env.pop("NPY_ENABLE_CPU_FEATURES", None)
        done = subprocess.run([sys.executable, __file__, "--worker", "--seeds", *map(str, args.seeds)], env=env,
                              capture_output=True, text=True, check=True)
        rows += [dict(json.loads(line), path=path) for line in done.stdout.splitlines() if line.startswith("{")]
    keys = ("fitness", "rmse_mm", "volume_pct", "esd_pct", "longest_pct")
    print(f"{'path':5} {'seed':>4} " + " ".join(f"{k:>11}" for k in keys))
    for row in rows:
        print(f"{row['path']:5} {row['seed']:4d} " + " ".join(
            f"{row[k]:11.4f}" if row.get(k) is not None else f"{'-':>11}" for k in keys))
    for key in keys:
        values = [row[key] for row in rows if row.get(key) is not None]
        print(f"{key}: {min(values):.4f} to {max(values):.4f} over {len(values)} runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
