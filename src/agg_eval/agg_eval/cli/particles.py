"""Complete particle models the seed's way (ch. 6) on turntable captures with stored truth:
each rock photographed all round on one side, turned over and photographed again; every side
reconstructed (SfM with foreground masks, scale from the four corner labels, the table
removed), the sides stitched by robust registration, meshed and measured against the rock's
true morphology stored beside the photos.

    agg sim turntable --out data/turntable --rocks 3 --seed 4
    agg eval particles --dataset data/turntable

The foreground masks are the dataset's masks (the renders' true rock masks for a simulated
dataset; the seed uses a U^2-Net detector), dilated by 3 px so the rock's rim is kept.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from agg_core.errors import UsageError
from agg_core.jsonio import dump_json

HELP = "two-side particle models from turntable captures against their stored true rocks"

INDICES = ("volume_m3", "equivalent_spherical_diameter_m", "longest_dimension_m", "intermediate_dimension_m",
           "shortest_dimension_m", "surface_area_m2")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dataset", required=True, type=Path, help="folder written by `agg sim turntable`")
    parser.add_argument("--limit", type=int, help="first N rocks only")
    parser.add_argument("--json", type=Path, help="write the per-rock results here")


def rock_folders(dataset: Path) -> list[Path]:
    folders = sorted(p for p in Path(dataset).glob("rock_*") if (p / "truth.json").is_file())
    if not folders:
        raise UsageError(f"{dataset}: no rock_*/truth.json (make a turntable dataset with `agg sim turntable`)")
    return folders


def load_side(folder: Path, side: dict) -> list:
    """The SfM views of one side: photo, K and dilated foreground mask per camera."""
    import cv2
    from agg_recon3d.core.sfm import SfmView

    views = []
    for index, camera in enumerate(side["cameras"]):
        image_path = folder / f"side{side['side']}" / "images" / f"{camera['name']}.png"
        mask_path = folder / f"side{side['side']}" / "masks" / f"{camera['name']}.png"
        bgr, mask = cv2.imread(str(image_path)), cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE)
        if bgr is None or mask is None:
            raise UsageError(f"{image_path if bgr is None else mask_path}: missing or unreadable")
        mask = cv2.dilate((mask > 127).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
        views.append(SfmView(f"side{side['side']}_{index:02d}", cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB),
                             np.asarray(camera["k"], float), mask=mask, stamp_ns=index))
    return views


def run(args: argparse.Namespace) -> int:
    from agg_recon3d.core.dense import DenseConfig
    from agg_recon3d.core.markers import MarkerConfig
    from agg_recon3d.core.particle_model import build_particle_model
    from agg_recon3d.core.reconstruction import ReconstructionConfig, reconstruct

    folders = rock_folders(args.dataset)[: args.limit] if args.limit else rock_folders(args.dataset)
    config = ReconstructionConfig(dense=DenseConfig(scale=1.0), voxel_m=0.001, remove_ground=True,
                                  ground_distance_m=0.002, ground_height_m=0.002,
                                  markers=MarkerConfig(layout="turntable", turntable_side_m=0.30))
    print(f"{'rock':10} {'side':>4} {'reg':>6} {'scale res %':>11} {'points':>8}   "
          + " ".join(f"{name.split('_')[0][:7]:>8}" for name in INDICES) + "   (errors %)")
    errors, rows = [], []
    for folder in folders:
        truth = json.loads((folder / "truth.json").read_text())
        rock = truth["particle_id"]
        started = time.perf_counter()
        sides = []
        for side in truth["sides"]:
            views = load_side(folder, side)
            result = reconstruct(views, config)
            print(f"{rock:10} {side['side']:4d} {result.report['registered']:3d}/{len(views):<2d} "
                  f"{100 * result.scale_residual:11.3f} {len(result.xyz):8d}   {result.message if not result.ok else ''}")
            if result.ok:
                sides.append(result.xyz)
        row = {"rock": rock, "sides_reconstructed": len(sides)}
        rows.append(row)
        if len(sides) < 2:
            print(f"{rock:10} no model: a side failed")
            continue
        model = build_particle_model(sides)
        if not model.ok:
            print(f"{rock:10} no model: {model.message}")
            row["message"] = model.message
            continue
        estimate = model.morphology.as_dict()
        row_errors = [100 * (estimate[name] / truth["morphology"][name] - 1) for name in INDICES]
        errors.append(row_errors)
        row.update(estimate=estimate, truth=truth["morphology"], errors_pct=dict(zip(INDICES, row_errors)),
                   message=model.message)
        print(f"{rock:10} {'both':>4} {'':>6} {'':>11} {len(model.points):8d}   "
              + " ".join(f"{e:+8.2f}" for e in row_errors) + f"   ({time.perf_counter() - started:.0f} s; {model.message})")
    mape = {}
    if errors:
        mape = dict(zip(INDICES, np.abs(np.array(errors)).mean(axis=0).tolist()))
        print(f"MAPE over {len(errors)} of {len(folders)} rocks: "
              + ", ".join(f"{name} {value:.2f}%" for name, value in mape.items()))
    if args.json:
        dump_json(args.json, {"rocks": rows, "mape_pct": mape})
    return 0 if len(errors) == len(folders) else 9     # ExitCode.NO_RESULT: some rock gave no model
