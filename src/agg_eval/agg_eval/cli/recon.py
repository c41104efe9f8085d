"""Multi-view reconstruction on simulated orbits with known geometry: registered images,
scale error, distance to the true surface (median, 95th percentile) and completeness, per
orbit and averaged.

    agg sim orbits --out data/orbits --count 3 --images 40 --width 1600 --height 1200 --seed 1
    agg eval recon --dataset data/orbits
    agg eval recon --dataset data/orbits_val --max-free-space-violations=-1,0,1,2   # a fusion sweep

A recorded run of the node on the bundled orbit (graphs/uav_reconstruction.yaml) is
evaluated against the bag's truth (its ground_truth.json and the true surfaces stored beside
it, agg_core.truth):

    agg eval recon --results out/uav_reconstruction/results --truth bags/sim_uav_orbit
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from agg_core.errors import UsageError
from agg_core.jsonio import dump_json

from agg_eval.volume import TRUTH_BASES

HELP = "multi-view reconstruction against simulated orbits (scale, surface error, completeness)"

COLUMNS = (("registered_pct", "reg %", "6.1f"), ("reprojection_error_px", "reproj px", "9.2f"),
           ("scale_error_pct", "scale err %", "11.3f"), ("scale_residual_pct", "legs %", "7.3f"),
           ("surface_error_median_mm", "med mm", "7.2f"), ("surface_error_p95_mm", "p95 mm", "7.2f"),
           ("pile_error_median_mm", "pile med", "8.2f"), ("pile_error_p95_mm", "pile p95", "8.2f"),
           ("completeness_5mm_pct", "compl5 %", "8.1f"), ("completeness_10mm_pct", "compl10 %", "9.1f"),
           ("volume_error_pct", "volume %", "8.2f"), ("ideal_volume_error_pct", "ideal %", "7.2f"),
           ("seconds", "s", "6.0f"))

#: bulk volume measures an orbit's cloud may be scored with (agg_core.volume's cell heights;
#: "surface" needs each point's viewpoint, which the fused cloud does not keep)
ORBIT_CELL_HEIGHTS = ("mean", "median", "max")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dataset", type=Path, help="folder written by `agg sim orbits`")
    parser.add_argument("--results", type=Path, help="bag recorded from multiview_reconstruction (cloud, poses, report)")
    parser.add_argument("--truth", type=Path, help="with --results: the replayed bag's folder (its ground_truth.json)")
    parser.add_argument("--namespace", default="/recon", help="with --results: the node's namespace")
    parser.add_argument("--dense-scale", type=float, default=0.5, help="image scale for dense stereo")
    parser.add_argument("--min-consistent-views", type=int, default=2,
                        help="dense fusion: other views whose depth must agree before a point is kept (a "
                             "setting of the CPU stereo: other than 2, it runs where COLMAP's could)")
    parser.add_argument("--dense-average", action="store_true",
                        help="dense fusion: each kept point is the mean of the agreeing views' points (the CPU "
                             "stereo's, like --min-consistent-views)")
    parser.add_argument("--max-free-space-violations", type=_number_list(int), default=[-1], metavar="N[,N...]",
                        help="dense fusion: drop a point more than N other views see past (-1: never); several: "
                             "each orbit reconstructed once and fused with each (a sweep to choose N on)")
    parser.add_argument("--free-space-support-ratio", type=_number_list(float), default=[0.0], metavar="R[,R...]",
                        help="dense fusion: ... more than N + R x the views agreeing with it (default 0); several: "
                             "swept with each N but -1 (the unfiltered fusion, run once)")
    parser.add_argument("--matching", default="auto", choices=("auto", "sequential", "exhaustive"))
    parser.add_argument("--sfm-threads", type=int, default=1,
                        help="SfM threads (default 1: the same poses, and so the same figures, on every run, as "
                             "the UAV graphs; -1: every core, faster, the figures differ slightly from run to run)")
    parser.add_argument("--cell-height", choices=ORBIT_CELL_HEIGHTS, default="mean",
                        help="bulk volume: a cell's height from its points (as `agg volume --cell-height`); the "
                             "'ideal %%' column is the same measure on perfect depth maps from the orbit's cameras")
    parser.add_argument("--base", choices=TRUTH_BASES, default="polygon",
                        help="bulk volume: the base through the edge of the square around the pile (polygon, "
                             "default) or the ground plane over the whole square (plane, RANSAC; as the UAV graph's "
                             "pile_volume)")
    parser.add_argument("--limit", type=int, help="first N orbits only")
    parser.add_argument("--json", type=Path, help="write the per-orbit results here")


def _colmap_fusion_will_do(args: argparse.Namespace, sweep) -> bool:
    """Whether none of the CPU fusion's own settings was asked for (so COLMAP's patch-match
    stereo may run where pycolmap has CUDA)."""
    return sweep == [(-1, 0.0)] and args.min_consistent_views == 2 and not args.dense_average


def run(args: argparse.Namespace) -> int:
    from agg_core.truth import TruthError, read_stored_surfaces
    from agg_recon3d.core.dense import DenseConfig
    from agg_recon3d.core.reconstruction import ReconstructionConfig, reconstruct_fusion_variants
    from agg_recon3d.core.sfm import SfmConfig

    from agg_eval.recon import evaluate_reconstruction, ideal_volume_error, load_orbit, marker_config_from_truth
    from agg_eval.volume import ROI_MARGIN_M

    if args.results is not None:
        return _run_recorded(args)
    if args.dataset is None:
        raise UsageError("give --dataset (simulated orbits) or --results with --truth (a recorded run)")
    folders = sorted(p for p in args.dataset.glob("orbit_*") if (p / "truth.json").is_file())
    if not folders:
        raise UsageError(f"{args.dataset}: no orbit_*/truth.json (make one with `agg sim orbits`)")
    folders = folders[: args.limit] if args.limit else folders
    sweep = fusion_sweep(args.max_free_space_violations, args.free_space_support_ratio)
    try:
        variants = [DenseConfig(scale=args.dense_scale, min_consistent_views=args.min_consistent_views,
                                average_consistent=args.dense_average, max_free_space_violations=violations,
                                free_space_support_ratio=ratio)
                    for violations, ratio in sweep]
    except ValueError as error:
        raise UsageError(f"dense stereo options: {error}") from None
    try:
        sfm = SfmConfig(matching=args.matching, threads=args.sfm_threads)
    except ValueError as error:
        raise UsageError(f"--sfm-threads {args.sfm_threads}: {error}") from None
    rows = []
    print(_header())
    for folder in folders:
        views, truth = load_orbit(folder)
        try:
            surfaces = read_stored_surfaces(folder, truth)
        except TruthError as error:
            raise UsageError(str(error)) from None
        # the free-space filter, the consistent-view count and the averaging are the CPU fusion's
        # (COLMAP's patch-match fusion reads none of them): asked for, they run the CPU stereo
        config = ReconstructionConfig(sfm=sfm, dense=variants[0],
                                      dense_method="auto" if _colmap_fusion_will_do(args, sweep) else "cpu",
                                      markers=marker_config_from_truth(truth))
        started = time.perf_counter()
        reconstructions = reconstruct_fusion_variants(views, config, variants)
        seconds = time.perf_counter() - started
        visible = np.load(folder / "visible_surface.npy")
        ideal = ideal_volume_error(truth, surfaces.surface(), args.cell_height, args.base)
        for (violations, ratio), reconstruction in zip(sweep, reconstructions):
            row = evaluate_reconstruction(reconstruction, truth, surfaces.surface(), visible, cell_height=args.cell_height,
                                          base=args.base)
            row.update(ideal_volume_error_pct=ideal, cell_height=args.cell_height, base=args.base,
                       orbit=f"{folder.name}{_variant_label(sweep, violations, ratio)}",
                       max_free_space_violations=violations, free_space_support_ratio=ratio, seconds=seconds,
                       width=views[0].rgb.shape[1],
                       height=views[0].rgb.shape[0], timings=reconstruction.report.get("timings", {}))
            rows.append(row)
            print(_format(row), flush=True)
        if not reconstructions[0].ok:
            print(f"{'':22} failed: {reconstructions[0].message}", file=sys.stderr)
    means = {variant: _mean([r for r in rows if (r["max_free_space_violations"], r["free_space_support_ratio"])
                             == variant], f"mean{_variant_label(sweep, *variant)}") for variant in sweep}
    for mean in means.values():
        print(_format(mean) + "   (scale and volume error: mean of absolute values)")
    print(f"{len(folders)} orbits of {rows[0]['images']} images {rows[0]['width']}x{rows[0]['height']}; dense scale "
          f"{args.dense_scale}, fusion {'averaged' if args.dense_average else 'single views'}, "
          f"{args.min_consistent_views} consistent views"
          + ("" if sweep == [(-1, 0.0)] else "; N, r: at most N + r x its agreeing views may see past a point "
             "(N -1: no limit)")
          + (f"; seconds: the reconstruction shared by the {len(sweep)} fusions" if len(sweep) > 1 else "")
          + "; surface error = distance of every reconstructed point to "
          "the true surface, "
          "pile = points over the ROI; completeness = true surface seen by >= 2 cameras with a point within 5 / 10 mm; "
          f"volume = bulk volume (agg volume, {args.cell_height} cell height, 10 mm cells, "
          + ("base through the edge of the" if args.base == "polygon" else "base the ground plane over the")
          + f" ROI square grown by {ROI_MARGIN_M} m) against the true surface's; ideal = the same measure on perfect depth "
          "maps from the true cameras (every 4th pixel; the measure's own bias on the capture)")
    if args.json:
        summary = {"orbits": rows, "dense_scale": args.dense_scale, "cell_height": args.cell_height, "base": args.base,
                   "config": repr(config)}
        if len(sweep) == 1:
            summary["mean"] = means[sweep[0]]
        else:
            summary["means"] = [dict(mean, max_free_space_violations=violations, free_space_support_ratio=ratio)
                                for (violations, ratio), mean in means.items()]
        dump_json(args.json, summary)
    return 0


def _number_list(kind: type):
    """An argparse type: numbers of `kind` separated by commas, none twice."""
    def parse(text: str) -> list:
        try:
            values = [kind(part) for part in text.split(",")]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: {kind.__name__} values separated by commas") from None
        if len(set(values)) != len(values):
            raise argparse.ArgumentTypeError(f"{text!r}: a value given twice")
        return values
    return parse


def fusion_sweep(violations: list[int], ratios: list[float]) -> list[tuple[int, float]]:
    """The (N, r) fusions of a sweep: every N with every r, but the unfiltered fusion (N -1,
    which reads no r) once, with r 0."""
    sweep = []
    for count in violations:
        sweep.extend([(count, 0.0)] if count < 0 else [(count, ratio) for ratio in ratios])
    return sweep


def _variant_label(sweep: list[tuple[int, float]], violations: int, ratio: float) -> str:
    """' N=0 r=0.25': which fusion of a sweep a row is (nothing without a sweep); the
    unfiltered one has no r."""
    label = ""
    if len({v for v, _ in sweep}) > 1:
        label += f" N={violations}"
    if violations >= 0 and len({r for v, r in sweep if v >= 0}) > 1:
        label += f" r={ratio:g}"
    return label


def _mean(rows: list[dict], label: str) -> dict:
    mean = {key: float(np.mean([r[key] for r in rows if key in r])) for key, _, _ in COLUMNS
            if any(key in r for r in rows)}
    mean.update(orbit=label, images=int(np.mean([r["images"] for r in rows])))
    # errors of either sign: their mean size
    for signed in ("scale_error_pct", "volume_error_pct", "ideal_volume_error_pct"):
        if signed in mean:
            mean[signed] = float(np.mean([abs(r[signed]) for r in rows if signed in r]))
    return mean
def _header() -> str:
    return f"{'orbit':22} {'images':>6} " + " ".join(f"{label:>{max(len(label), 6)}}" for _, label, _ in COLUMNS)


def _format(row: dict) -> str:
    cells = []
    for key, label, spec in COLUMNS:
        width = max(len(label), 6)
        cells.append(f"{row[key]:{width}{spec[spec.index('.'):]}}" if key in row else f"{'-':>{width}}")
    return f"{row['orbit']:22} {row['images']:6d} " + " ".join(cells)


def _run_recorded(args: argparse.Namespace) -> int:
    import json

    from agg_core.truth import TruthError, read_stored_surfaces
    from agg_ros.convert import pointcloud2_to_xyz
    from agg_tools.testing import read_bag_messages

    from agg_eval.recon import evaluate_metric_cloud, ideal_volume_error
    from agg_eval.volume import ROI_MARGIN_M

    if args.truth is None or not (args.truth / "ground_truth.json").is_file():
        raise UsageError("--results needs --truth: the replayed bag's folder with ground_truth.json")
    truth = json.loads((args.truth / "ground_truth.json").read_text())
    if "capture" not in truth:
        raise UsageError(f"{args.truth}: its ground truth has no orbit capture (not a UAV orbit bag)")
    try:
        surfaces = read_stored_surfaces(args.truth, truth)
    except TruthError as error:
        raise UsageError(str(error)) from None
    ns = args.namespace.rstrip("/")
    topics = [f"{ns}/report", f"{ns}/cloud", f"{ns}/camera_poses"]
    recorded = read_bag_messages(args.results, topics)
    reports = recorded.of(topics[0])
    if not reports:
        raise UsageError(f"{args.results}: no {topics[0]} recorded")
    report = reports[-1]
    print(f"report: ok {report.ok}, {report.registered}/{report.images} keyframes registered "
          f"({report.images_received} images received, {report.images_skipped} skipped), reprojection "
          f"{report.reprojection_error_px:.2f} px, scale {report.scale_m_per_unit:.5f} m/unit, "
          f"{'camera centres' if report.frame == 'poses' else 'marker legs'} agree within "
          f"{report.scale_residual:.3%}, {report.points} points, {report.seconds:.0f} s; {report.message}")
    row = {"orbit": args.truth.name, "images": int(report.images),
           "registered_pct": 100.0 * report.registered / max(report.images_received, 1),
           "reprojection_error_px": report.reprojection_error_px, "scale_residual_pct": 100 * report.scale_residual,
           "seconds": report.seconds}
    clouds, poses = recorded.of(topics[1]), recorded.of(topics[2])
    if report.ok and clouds and poses:
        names = {image["stamp_ns"]: image["camera"] for image in truth["images"]}
        centres = {names[int(stamp)]: np.array([pose.position.x, pose.position.y, pose.position.z])
                   for stamp, pose in zip(report.registered_stamps_ns, poses[-1].poses) if int(stamp) in names}
        row.update(evaluate_metric_cloud(pointcloud2_to_xyz(clouds[-1]), centres, truth, surfaces.surface(),
                                         in_world=report.frame == "poses", cell_height=args.cell_height,
                                         base=args.base))
        # the same measure on perfect depth maps from the bag's own cameras: the bias a
        # flawless reconstruction of this flight would still show (as --dataset's column)
        if truth.get("cameras"):
            row.update(ideal_volume_error_pct=ideal_volume_error(truth, surfaces.surface(), args.cell_height, args.base),
                       cell_height=args.cell_height, base=args.base)
    print(_header())
    print(_format(row))
    print("registered % of the images received; scale error from the camera centres; surface error = distance of "
          "every published point to the true surface, pile = points over the ROI; volume = bulk volume "
          f"({args.cell_height} cell height, 10 mm cells, "
          + ("base through the edge of the" if args.base == "polygon" else "base the ground plane over the")
          + f" ROI square grown by {ROI_MARGIN_M} m) against the true surface's; ideal = the same measure on perfect depth maps "
          "from the bag's cameras (every 4th pixel)")
    if args.json:
        dump_json(args.json, row)
    return 0 if report.ok else 9     # ExitCode.NO_RESULT: the run published no cloud
