"""The particle library of scanned rocks: complete models built from two or more
reconstructed sides (seed ch. 6), stitched, meshed and measured, then added beside the
simulated ones so the synthetic world can use real shapes.

    agg library add --library data/library --id quarry_017 --sides top.ply bottom.ply [--category RR3]
    agg library list --library data/library
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agg_core.errors import ExitCode, UsageError
from agg_core.jsonio import dump_json

HELP = "add complete particle models built from reconstructed sides to a particle library"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="library_verb", metavar="add|list", required=True)
    add = sub.add_parser("add", help="stitch, mesh and measure a rock from its sides; add it to the library")
    add.add_argument("--library", required=True, type=Path, help="library folder (library.json; created if absent)")
    add.add_argument("--id", required=True, help="particle id (file name of its mesh)")
    add.add_argument("--sides", required=True, nargs="+", type=Path, help="metric point clouds of the sides (PLY, PCD, XYZ)")
    add.add_argument("--category", default="scanned", help="size category, e.g. RR3")
    add.add_argument("--specific-gravity", type=float, default=2.65)
    add.add_argument("--voxel", type=float, default=0.002, help="registration voxel (m)")
    add.add_argument("--replace", action="store_true", help="replace a particle with the same id")
    listing = sub.add_parser("list", help="the library's particles")
    listing.add_argument("--library", required=True, type=Path)


def _entries(library: Path) -> dict:
    index = library / "library.json"
    return json.loads(index.read_text()) if index.is_file() else {"particles": []}


def run(args: argparse.Namespace) -> int:
    import numpy as np
    import open3d as o3d
    from agg_core.units import WATER_DENSITY_KG_M3

    from agg_recon3d.core.particle_model import ParticleModelConfig, build_particle_model

    if args.library_verb == "list":
        for entry in _entries(args.library)["particles"]:
            morphology = entry["morphology"]
            print(f"{entry['particle_id']:16} {entry['category']:8} {entry.get('source', 'procedural'):10} "
                  f"ESD {morphology['equivalent_spherical_diameter_m'] * 1000:6.1f} mm  "
                  f"volume {morphology['volume_m3'] * 1e6:8.1f} cm^3  mass {entry['mass_kg']:.3f} kg")
        return ExitCode.OK
    if not args.specific_gravity > 0 or not args.voxel > 0:
        raise UsageError("--specific-gravity and --voxel must be positive")
    library = _entries(args.library)
    if any(e["particle_id"] == args.id for e in library["particles"]) and not args.replace:
        raise UsageError(f"{args.library}: particle {args.id!r} exists (--replace to overwrite)")
    sides = []
    for path in args.sides:
        if not path.is_file():
            raise UsageError(f"{path}: no such file")
        cloud = o3d.io.read_point_cloud(str(path))
        if len(cloud.points) == 0:
            raise UsageError(f"{path}: no points read (PLY, PCD or XYZ expected)")
        sides.append(np.asarray(cloud.points))
    model = build_particle_model(sides, ParticleModelConfig(voxel_m=args.voxel))
    if not model.ok:
        print(f"not added: {model.message}")
        return ExitCode.NO_RESULT
    args.library.mkdir(parents=True, exist_ok=True)
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(model.vertices), o3d.utility.Vector3iVector(model.faces))
    o3d.io.write_triangle_mesh(str(args.library / f"{args.id}.ply"), mesh)
    entry = {"particle_id": args.id, "category": args.category, "source": "scanned",
             "mass_kg": model.morphology.volume_m3 * args.specific_gravity * WATER_DENSITY_KG_M3,
             "specific_gravity": args.specific_gravity, "morphology": model.morphology.as_dict(),
             "sides": [str(p) for p in args.sides], "registration_fitness": model.fitness[1:],
             "registration_rmse_m": model.rmse_m[1:]}
    library["particles"] = [e for e in library["particles"] if e["particle_id"] != args.id] + [entry]
    dump_json(args.library / "library.json", library)
    print(f"added {args.id}: {model.message}; mass {entry['mass_kg']:.3f} kg")
    return ExitCode.OK
