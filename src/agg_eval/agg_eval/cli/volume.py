"""`agg volume` against a simulated pile's stored truth: the bulk volume of a recorded UAV
reconstruction (or LiDAR map cloud) inside the truth's region of interest, against the true
surface's volume on the same grid; or of every LiDAR scan of an `agg sim piles` dataset
against its scene's stored surface, per pile and over the piles.

    agg eval volume --results out/uav_stockpile/results --truth bags/sim_uav_orbit
    agg eval volume --dataset data/piles_test            # a piles dataset, or a folder of them
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from agg_core.errors import ExitCode, UsageError
from agg_core.volume import CELL_HEIGHTS

from agg_eval.volume import ROI_MARGIN_M, square

HELP = "bulk volume of a recorded cloud against the simulated pile's true surface"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--results", type=Path, help="a results bag with the pile's cloud (with --truth)")
    parser.add_argument("--truth", type=Path, help="the simulated bag (ground_truth.json, stored surfaces)")
    parser.add_argument("--dataset", type=Path, help="or an `agg sim piles` dataset (or a folder of them): each "
                        "scene's LiDAR scan against its stored surface")
    parser.add_argument("--cell-height", choices=CELL_HEIGHTS, default="mean",
                        help="a cell's height from its points, as agg volume's (default mean; surface: from each "
                             "scanner's surface, the scanner positions a dataset's lidar_positions_m or a results "
                             "cloud's vp_x, vp_y, vp_z)")
    parser.add_argument("--limit", type=int, help="--dataset: the first N scenes of each folder")
    parser.add_argument("--base", choices=("polygon", "plane", "lowest"), default="polygon",
                        help="polygon (the base through the square around the pile, volume inside it; default), plane "
                             "(the ground plane, RANSAC, as the UAV graph's pile_volume) or, --dataset only, lowest "
                             "(through the lowest points of the scan's edge); plane and lowest counted inside the square")
    parser.add_argument("--ideal", action="store_true",
                        help="--results of a UAV orbit: also the same measure on perfect depth maps from the bag's "
                             "cameras (the measure's own bias on the capture; about 20 s)")
    parser.add_argument("--topic", help="the cloud topic (default: as agg volume chooses)")
    parser.add_argument("--cell", type=float, default=0.01, metavar="M", help="grid cell in m (default 0.01)")
    parser.add_argument("--margin", type=float, default=ROI_MARGIN_M, metavar="M",
                        help=f"the region: the truth's ROI square grown by this much on each side (default {ROI_MARGIN_M} m)")


def _run_dataset(args: argparse.Namespace) -> int:
    """Every scene of the piles dataset: its scan's volume inside the square around the pile
    (the region of interest grown by --margin) against the stored true surface's."""
    from agg_core.truth import TruthError, read_stored_surfaces
    from agg_core.volume import pile_volume

    from agg_eval.seg3d import dataset_folders
    from agg_eval.volume import true_volume_in_polygon

    folders = dataset_folders(args.dataset)
    if not folders:
        raise UsageError(f"{args.dataset}: not a piles dataset (no scene_*.npz, nor folders of them; make one with "
                         "`agg sim piles`)")
    errors, settled, folder_of = [], [], []
    for folder in folders:
        manifest = folder / "dataset.json"
        document = json.loads(manifest.read_text()) if manifest.is_file() else {}
        rig = document.get("lidar_rig")
        positions = np.asarray(document.get("lidar_positions_m", []), float).reshape(-1, 3)
        if args.cell_height == "surface" and not len(positions):
            raise UsageError(f"{manifest}: no lidar_positions_m (each scanner's position, written by `agg sim piles` "
                             "since 2026-12-24): make the dataset again, or use another --cell-height")
        if args.base != "polygon" and not (rig and "roi_m" in rig and "coverage" in rig):
            raise UsageError(f"{manifest}: no lidar_rig with roi_m and coverage (the square the rig scans, written "
                             "by `agg sim piles`): make the dataset again, or use --base polygon")
        scanned_half = rig["roi_m"] * rig["coverage"] / 2 if rig else None
        for scene in sorted(folder.glob("scene_*.npz"))[: args.limit]:
            truth = json.loads(scene.with_suffix(".json").read_text())
            try:
                surfaces = read_stored_surfaces(folder, truth)
            except TruthError as error:
                raise UsageError(f"{scene.with_suffix('.json')}: {error}") from None
            with np.load(scene) as data:
                xyz = np.asarray(data["xyz"], np.float64)
                scanner = np.asarray(data["lidar_id"], np.int64) if "lidar_id" in data.files else None
            viewpoints = None
            if args.cell_height == "surface":
                if scanner is None or scanner.max(initial=0) >= len(positions):
                    raise UsageError(f"{scene}: its lidar_id does not index the {len(positions)} lidar_positions_m "
                                     f"of {manifest}")
                viewpoints = positions[scanner]
            # a pile the simulator stopped before it came to rest may hold rocks in the air: the
            # true surface then counts the air under them (stats written by `agg sim piles`)
            stats = truth.get("stats", {})
            settled.append(stats.get("at_rest", True) is not False)
            if args.base == "polygon":
                polygon = square(truth.get("roi_m", 2.0) / 2 + args.margin)
            else:
                # the ground plane: the volume inside the square the rig scans (its rays' ground
                # grid); beyond it the scan holds only the sides of rocks that rolled out
                polygon = square(scanned_half)
            try:
                measured = pile_volume(xyz, base=args.base, polygon_xy=polygon, cell_m=args.cell,
                                       cell_height=args.cell_height, viewpoints=viewpoints)
            except ValueError as error:
                print(f"{folder.name}/{scene.stem}: no volume: {error}")
                errors.append(np.nan)
                folder_of.append(folder.name)
                continue
            true = true_volume_in_polygon(*surfaces.surface(), polygon, args.cell)
            errors.append(100.0 * (measured.volume_m3 / true - 1))
            folder_of.append(folder.name)
            unsettled = "" if settled[-1] else (f" (not at rest when the simulator stopped, fastest rock "
                                                f"{stats.get('max_speed_m_s', float('nan')):.2f} m/s: rocks "
                                                "in the air count their column in the truth)")
            print(f"{folder.name}/{scene.stem}: {measured.points:,} points, volume {measured.volume_m3:.5f} m^3, "
                  f"true {true:.5f} m^3: error {errors[-1]:+.2f}%{unsettled}")
    errors = np.array(errors)
    settled = np.array(settled, bool)
    measured = errors[np.isfinite(errors)]
    if not len(measured):
        print(f"{len(errors)} piles: none measured")
        return ExitCode.NO_RESULT
    if len(folders) > 1:                                  # each mix of a folder of datasets on its own
        names = np.array(folder_of)
        for name in dict.fromkeys(folder_of):
            own = errors[(names == name) & np.isfinite(errors)]
            if len(own):
                print(f"  {name}: {len(own)} piles, mean error {own.mean():+.2f}%, mean |error| "
                      f"{np.abs(own).mean():.2f}%, largest |error| {np.abs(own).max():.2f}%")
    base = {"polygon": "base through the square's edge", "plane": "base the ground plane, inside the scanned square",
            "lowest": "base through the lowest edge points, inside the scanned square"}[args.base]
    print(f"{len(errors)} piles, {len(measured)} measured ({args.cell * 1000:g} mm cells, {args.cell_height} height per "
          f"cell, {base}): mean error {measured.mean():+.2f}%, mean |error| {np.abs(measured).mean():.2f}%, "
          f"largest |error| {np.abs(measured).max():.2f}%")
    at_rest = errors[np.isfinite(errors) & settled]
    if len(at_rest) < len(measured):
        print(f"  {len(measured) - len(at_rest)} of them not at rest when the simulator stopped; "
              + (f"the {len(at_rest)} at rest: mean error {at_rest.mean():+.2f}%, mean |error| "
                 f"{np.abs(at_rest).mean():.2f}%" if len(at_rest) else "none at rest"))
    return ExitCode.OK


def run(args: argparse.Namespace) -> int:
    if args.dataset is not None:
        if args.results is not None or args.truth is not None:
            raise UsageError("--dataset, or --results with --truth: not both")
        return _run_dataset(args)
    if args.results is None or args.truth is None:
        raise UsageError("give --results BAG with --truth SIM_BAG, or --dataset PILES")
    from agg_core.truth import TruthError, read_stored_surfaces
    from agg_tools.cli.volume import read_cloud

    from agg_eval.recon import marker_to_world
    from agg_eval.volume import volume_against_truth

    document = args.truth / "ground_truth.json"
    if not document.is_file():
        raise UsageError(f"{args.truth}: no ground_truth.json")
    truth = json.loads(document.read_text())
    try:
        surfaces = read_stored_surfaces(args.truth, truth)
    except TruthError as error:
        raise UsageError(f"{args.truth}: {error} (the volume is checked against the stored true surface)") from None
    if args.base == "lowest":
        raise UsageError("--base lowest is for --dataset (a LiDAR scan filling its square); with --results: polygon "
                         "or plane")
    if args.ideal and not truth.get("cameras"):
        raise UsageError(f"--ideal: {args.truth} has no orbit cameras in its truth (not a UAV orbit's bag)")
    if args.ideal and args.cell_height == "surface":
        raise UsageError("--ideal: perfect depth maps carry no scanner origins for --cell-height surface")
    xyz, viewpoints, origin = read_cloud(args.results, args.topic, with_viewpoints=True)
    if args.cell_height == "surface" and viewpoints is None:
        raise UsageError(f"{origin}: --cell-height surface needs each point's scanner origin (fields vp_x, vp_y, vp_z)")
    if "(frame marker_ground)" in origin:
        xyz = marker_to_world(xyz, truth)                 # the marker ground frame placed where the truth is
        viewpoints = None if viewpoints is None else marker_to_world(viewpoints, truth)
    half = truth.get("roi_m", 2.0) / 2 + args.margin
    measured, true, error = volume_against_truth(xyz, *surfaces.surface(), truth.get("roi_m", 2.0), margin_m=args.margin,
                                                 cell_m=args.cell, cell_height=args.cell_height,
                                                 viewpoints=viewpoints if args.cell_height == "surface" else None,
                                                 base=args.base)
    print(f"{origin}: {measured.points:,} points in the {2 * half:g} m square around the pile")
    where = "base through the square's edge" if args.base == "polygon" else "base the ground plane"
    print(f"volume {measured.volume_m3:.5f} m^3 ({where}, {args.cell_height} cell height, cell {args.cell * 1000:g} mm); "
          f"true {true:.5f} m^3: error {error:+.2f}%")
    if args.ideal:
        # a UAV orbit's bag: what the same measure gives on perfect depth maps from its cameras
        from agg_eval.recon import ideal_depth_cloud

        _, _, ideal = volume_against_truth(ideal_depth_cloud(truth, surfaces.surface()), *surfaces.surface(),
                                           truth.get("roi_m", 2.0), margin_m=args.margin, cell_m=args.cell,
                                           cell_height=args.cell_height, base=args.base)
        print(f"ideal: {ideal:+.2f}% with the same measure on perfect depth maps from the bag's {len(truth['cameras'])} "
              "cameras (every 4th pixel; the measure's own bias on this capture)")
    return ExitCode.OK if np.isfinite(error) else ExitCode.USAGE
