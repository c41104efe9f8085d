"""Studies over a particle library (seed ch. 6). `shape2d3d`: every rock's 3D indices (3D FER,
c/b, b/a, sphericity) against the 2D indices (2D FER, circularity) of its silhouettes from the
seed's turntable views and from the top, the correlations over the library and the seed's
comparison figures (6-7a, 6-7b, 6-8), in an HTML page with the per-rock table (CSV, JSON).

    agg sim library --out data/library --rr3 40 --rr4 40 --rr5 5
    agg study shape2d3d --library data/library --out out/shape2d3d
    agg study shape2d3d --library data/scanned --views 12 --elevation 35 --no-top
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from agg_core.errors import ExitCode, UsageError

HELP = "studies over a particle library: 2D against 3D shape (seed ch. 6.3)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    studies = parser.add_subparsers(dest="study", metavar="STUDY", required=True)
    shape = studies.add_parser("shape2d3d", help="multi-view 2D shape indices against the 3D ones, per rock and "
                               "over the library", description=__doc__,
                               formatter_class=argparse.RawDescriptionHelpFormatter)
    shape.add_argument("--library", required=True, type=Path,
                       help="a particle library folder: library.json and <particle_id>.ply per rock "
                            "(`agg sim library`, `agg library add`)")
    shape.add_argument("--out", type=Path, default=Path("out/shape2d3d"),
                       help="folder for index.html, the figures, rocks.csv and study.json (default out/shape2d3d)")
    shape.add_argument("--views", type=int, default=12,
                       help="side views around each rock, evenly turned (default 12: the seed's 30 degrees)")
    shape.add_argument("--elevation", type=float, default=35.0,
                       help="the side views' camera angle above the table in degrees (default 35; the seed: 30-45)")
    shape.add_argument("--no-top", action="store_true", help="leave out the view straight down")
    shape.add_argument("--pixels", type=int, default=256, help="silhouette pixels across a rock's longest dimension")
    shape.add_argument("--limit", type=int, help="the first N rocks only")
    shape.add_argument("--quiet", action="store_true", help="no progress bar")


def read_library(folder: Path, limit: int | None = None) -> list[tuple[dict, Path]]:
    """(library.json entry, mesh file) per rock, in the library's order; a missing index, a
    malformed entry or a missing mesh is an error naming it."""
    index = folder / "library.json"
    if not index.is_file():
        raise UsageError(f"{folder}: no library.json (a library from `agg sim library` or `agg library add`)")
    try:
        entries = json.loads(index.read_text())["particles"]
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise UsageError(f"{index}: not a particle library ({error})") from None
    if not isinstance(entries, list) or not entries:
        raise UsageError(f"{index}: holds no particles")
    rocks = []
    for position, entry in enumerate(entries[:limit]):
        if not isinstance(entry, dict) or "particle_id" not in entry:
            raise UsageError(f"{index}: particles[{position}] has no particle_id")
        mesh = folder / f"{entry['particle_id']}.ply"
        if not mesh.is_file():
            raise UsageError(f"{index}: particles[{position}] ({entry['particle_id']}): no mesh {mesh}")
        rocks.append((entry, mesh))
    return rocks


def _stored_morphology(entry: dict, index: Path):
    """The rock's 3D indices as the library stored them (its truth), or None to measure them."""
    from agg_core.morphology3d import Morphology3D

    stored = entry.get("morphology")
    if stored is None:
        return None
    try:
        return Morphology3D(**stored)
    except TypeError as error:
        raise UsageError(f"{index}: {entry['particle_id']}: morphology is not a 3D morphology ({error})") from None


def run(args: argparse.Namespace) -> int:
    import numpy as np
    import open3d as o3d
    from agg_core.morphology3d import MorphologyError
    from tqdm import tqdm

    from agg_recon3d.core.shape_study import (
        StudyConfig,
        StudyError,
        study_particle,
        summarise_study,
        summary_lines,
        write_study_report,
    )

    try:
        config = StudyConfig(side_views=args.views, elevation_deg=args.elevation, top_view=not args.no_top,
                             pixels=args.pixels)
    except StudyError as error:
        raise UsageError(str(error)) from None
    rocks = read_library(args.library, args.limit)
    shapes = []
    for entry, path in tqdm(rocks, desc="rocks", unit="rock", disable=args.quiet, file=sys.stderr):
        mesh = o3d.io.read_triangle_mesh(str(path))
        vertices, faces = np.asarray(mesh.vertices, float), np.asarray(mesh.triangles)
        if len(faces) < 4:
            raise UsageError(f"{path}: no triangles (not a mesh, or an empty one)")
        try:
            shapes.append(study_particle(str(entry["particle_id"]), str(entry.get("category") or ""), vertices, faces,
                                         config, _stored_morphology(entry, args.library / "library.json")))
        except MorphologyError as error:
            raise UsageError(f"{path}: {error}") from None
    summary = summarise_study(shapes)
    written = write_study_report(args.out, shapes, summary, config, title=f"2D and 3D particle shape: {args.library}")
    for line in summary_lines(summary, config):
        print(line)
    print(f"wrote {written['page']} (figures, {written['csv'].name}, {written['json'].name})")
    return ExitCode.OK
