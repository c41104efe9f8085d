"""Multi-view reconstruction on simulated orbits with known geometry: registered images,
scale error, distance to the true surface (median, 95th percentile) and completeness, per
orbit and averaged.

    agg sim orbits --out data/orbits --count 3 --images 40 --width 1600 --height 1200 --seed 1
    agg eval recon --dataset data/orbits
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from agg_core.errors import UsageError
from agg_core.jsonio import dump_json

HELP = "multi-view reconstruction against simulated orbits (scale, surface error, completeness)"

COLUMNS = (("registered_pct", "reg %", "6.1f"), ("reprojection_error_px", "reproj px", "9.2f"),
           ("scale_error_pct", "scale err %", "11.3f"), ("scale_residual_pct", "legs %", "7.3f"),
           ("surface_error_median_mm", "med mm", "7.2f"), ("surface_error_p95_mm", "p95 mm", "7.2f"),
           ("pile_error_median_mm", "pile med", "8.2f"), ("pile_error_p95_mm", "pile p95", "8.2f"),
           ("completeness_5mm_pct", "compl5 %", "8.1f"), ("completeness_10mm_pct", "compl10 %", "9.1f"),
           ("seconds", "s", "6.0f"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dataset", required=True, type=Path, help="folder written by `agg sim orbits`")
    parser.add_argument("--dense-scale", type=float, default=0.5, help="image scale for dense stereo")
    parser.add_argument("--matching", default="auto", choices=("auto", "sequential", "exhaustive"))
    parser.add_argument("--limit", type=int, help="first N orbits only")
    parser.add_argument("--json", type=Path, help="write the per-orbit results here")


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    import open3d as o3d

    from agg_recon3d.core.dense import DenseConfig
    from agg_recon3d.core.multiview_eval import evaluate_reconstruction, load_orbit, marker_config_from_truth
    from agg_recon3d.core.reconstruction import ReconstructionConfig, reconstruct
    from agg_recon3d.core.sfm import SfmConfig

    folders = sorted(p for p in args.dataset.glob("orbit_*") if (p / "truth.json").is_file())
    if not folders:
        raise UsageError(f"{args.dataset}: no orbit_*/truth.json (make one with `agg sim orbits`)")
    folders = folders[: args.limit] if args.limit else folders
    rows = []
    header = f"{'orbit':10} {'images':>6} " + " ".join(f"{label:>{len(label) if len(label) > 6 else 6}}"
                                                         for _, label, _ in COLUMNS)
    print(header)
    for folder in folders:
        views, truth = load_orbit(folder)
        config = ReconstructionConfig(sfm=SfmConfig(matching=args.matching), dense=DenseConfig(scale=args.dense_scale),
                                      markers=marker_config_from_truth(truth))
        started = time.perf_counter()
        reconstruction = reconstruct(views, config)
        seconds = time.perf_counter() - started
        mesh = o3d.io.read_triangle_mesh(str(folder / "surface.ply"))
        visible = np.load(folder / "visible_surface.npy")
        row = evaluate_reconstruction(reconstruction, truth, (np.asarray(mesh.vertices), np.asarray(mesh.triangles)),
                                      visible)
        row.update(orbit=folder.name, seconds=seconds, width=views[0].rgb.shape[1], height=views[0].rgb.shape[0],
                   timings=reconstruction.report.get("timings", {}))
        rows.append(row)
        print(_format(row), flush=True)
        if not reconstruction.ok:
            print(f"{'':10} failed: {reconstruction.message}", file=sys.stderr)
    mean = {key: float(np.mean([r[key] for r in rows if key in r])) for key, _, _ in COLUMNS
            if any(key in r for r in rows)}
    mean.update(orbit="mean", images=int(np.mean([r["images"] for r in rows])))
    if "scale_error_pct" in mean:
        mean["scale_error_pct"] = float(np.mean([abs(r["scale_error_pct"]) for r in rows if "scale_error_pct" in r]))
    print(_format(mean) + "   (scale error: mean of absolute values)")
    print(f"{len(rows)} orbits of {rows[0]['images']} images {rows[0]['width']}x{rows[0]['height']}; dense scale "
          f"{args.dense_scale}; surface error = distance of every reconstructed point to the true surface, "
          "pile = points over the ROI; completeness = true surface seen by >= 2 cameras with a point within 5 / 10 mm")
    if args.json:
        dump_json(args.json, {"orbits": rows, "mean": mean, "dense_scale": args.dense_scale,
                              "config": replace(config, markers=None).__repr__()})
    return 0


def _format(row: dict) -> str:
    cells = []
    for key, label, spec in COLUMNS:
        width = max(len(label), 6)
        cells.append(f"{row[key]:{width}{spec[spec.index('.'):]}}" if key in row else f"{'-':>{width}}")
    return f"{row['orbit']:10} {row['images']:6d} " + " ".join(cells)
