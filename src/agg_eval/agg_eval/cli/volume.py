"""`agg volume` against a simulated pile's stored truth: the bulk volume of a recorded UAV
reconstruction (or LiDAR map cloud) inside the truth's region of interest, against the true
surface's volume on the same grid.

    agg eval volume --results out/uav_stockpile/results --truth bags/sim_uav_orbit
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from agg_core.errors import ExitCode, UsageError

HELP = "bulk volume of a recorded cloud against the simulated pile's true surface"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--results", type=Path, required=True, help="a results bag with the pile's cloud")
    parser.add_argument("--truth", type=Path, required=True, help="the simulated bag (ground_truth.json, stored surfaces)")
    parser.add_argument("--topic", help="the cloud topic (default: as agg volume chooses)")
    parser.add_argument("--cell", type=float, default=0.01, metavar="M", help="grid cell in m (default 0.01)")
    parser.add_argument("--margin", type=float, default=0.2, metavar="M",
                        help="the region: the truth's ROI square grown by this much on each side (default 0.2 m)")


def run(args: argparse.Namespace) -> int:
    from agg_core.truth import TruthError, read_stored_surfaces
    from agg_core.volume import pile_volume
    from agg_tools.cli.volume import read_cloud

    from agg_eval.recon import marker_to_world
    from agg_eval.volume import true_volume_in_polygon

    document = args.truth / "ground_truth.json"
    if not document.is_file():
        raise UsageError(f"{args.truth}: no ground_truth.json")
    truth = json.loads(document.read_text())
    try:
        surfaces = read_stored_surfaces(args.truth, truth)
    except TruthError as error:
        raise UsageError(f"{args.truth}: {error} (the volume is checked against the stored true surface)") from None
    xyz, origin = read_cloud(args.results, args.topic)
    if "(frame marker_ground)" in origin:
        xyz = marker_to_world(xyz, truth)                 # the marker ground frame placed where the truth is
    half = truth.get("roi_m", 2.0) / 2 + args.margin
    polygon = [(-half, -half), (half, -half), (half, half), (-half, half)]
    measured = pile_volume(xyz, base="polygon", polygon_xy=polygon, cell_m=args.cell)
    true = true_volume_in_polygon(*surfaces.surface(), polygon, args.cell)
    error = 100.0 * (measured.volume_m3 / true - 1)
    print(f"{origin}: {measured.points:,} points in the {2 * half:g} m square around the pile")
    print(f"volume {measured.volume_m3:.5f} m^3 (base through the square's edge, cell {args.cell * 1000:g} mm); "
          f"true {true:.5f} m^3: error {error:+.2f}%")
    return ExitCode.OK if np.isfinite(error) else ExitCode.USAGE
