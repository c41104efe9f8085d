"""The whole stockpile chain against simulated piles with per-rock truth (seed ch. 10):
segmentation (PointGroup, or the true labels with --segmentation truth), completion,
morphology and mass of each rock matched to its true rock, MAPE per index for all matched
rocks and at each shape-percentage level; the SP threshold's row is the headline.

    agg eval stockpile --dataset data/piles_test
    agg eval stockpile --dataset data/piles_test --segmentation truth
    agg eval stockpile --dataset data/piles_test --graph graphs/lidar_stockpile.yaml   # as the graph
    agg sim orbits --out data/uav_orbits --capture-seeds 1 2
    agg eval stockpile --orbits data/uav_orbits   # UAV orbits, reconstructed first

With --orbits each pile is a UAV orbit of `agg sim orbits` (with --capture-seeds, the bundled
bag's capture: 24 images of 1024 x 768 on two orbits around a 100-rock RR3 pile; the bag is
seed 0), its photos JPEG-compressed at quality 95 as the bag's are, reconstructed as
graphs/uav_stockpile.yaml does (markers, full-resolution dense stereo, crop, ground removal,
25,000 points/m^2), each point labelled with the nearest true rock (the rock meshes stored
with the orbit) within 15 mm, then segmented, completed and matched like a scan, with the
graph's shape_completion settings (the flags override them).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agg_core.errors import UsageError
from agg_core.jsonio import dump_json

HELP = "segmentation + completion + morphology of simulated piles against their per-rock truth"

_SHORT = {"equivalent_spherical_diameter_m": "ESD", "shortest_dimension_m": "a", "intermediate_dimension_m": "b",
          "longest_dimension_m": "c", "flat_elongated_ratio": "FER", "surface_area_m2": "area", "volume_m3": "volume",
          "mass_kg": "mass"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dataset", type=Path, help="folder written by `agg sim piles` (or of several)")
    parser.add_argument("--orbits", type=Path,
                        help="instead of --dataset: a folder of UAV orbits written by `agg sim orbits` (their "
                             "photos and stored truth), reconstructed first")
    parser.add_argument("--graph", type=Path,
                        help="the graph whose shape_completion parameters analyse the piles, under the flags below "
                             "(with --dataset: e.g. graphs/lidar_stockpile.yaml, default none: the analysis' "
                             "defaults); with --orbits its multiview_reconstruction parameters also reconstruct "
                             "the orbits (default graphs/uav_stockpile.yaml)")
    parser.add_argument("--dense-average", action=argparse.BooleanOptionalAction,
                        help="with --orbits: dense fusion averages the agreeing views' points (default: the graph's)")
    parser.add_argument("--min-consistent-views", type=int,
                        help="with --orbits: dense fusion's agreeing views per point (default: the graph's)")
    parser.add_argument("--segmentation", default="pointgroup", choices=("pointgroup", "geometric", "truth"))
    parser.add_argument("--seg-weights", type=Path, help="pointgroup weights (default: the committed file)")
    parser.add_argument("--seg-set", action="append", default=[], metavar="FIELD=VALUE",
                        help="pointgroup decoding setting, as `agg eval seg3d --set` (e.g. test_time_turns=1)")
    parser.add_argument("--weights", type=Path, help="completion weights (default: the committed file)")
    parser.add_argument("--sp-threshold", type=float, help="default: the analysis' (0.75, the seed's)")
    parser.add_argument("--volume-correction",
                        help="none, seed_densely_stacked, seed_flat_layered or a factor (default: none; with "
                             "--graph the graph's)")
    parser.add_argument("--min-instance-score", type=float,
                        help="instances the segmenter scored lower are left out of the statistics (default: the "
                             "analysis', chosen on the validation piles)")
    parser.add_argument("--clean-partial", action=argparse.BooleanOptionalAction,
                        help="drop statistical outliers of each instance before completing it (default: the "
                             "analysis', on)")
    parser.add_argument("--partial-std-ratio", type=float,
                        help="the outlier step's cut, sigmas of the mean neighbour distance (default: the analysis' 3)")
    parser.add_argument("--smooth-partial-neighbours", type=int,
                        help="move each partial's points onto the plane of this many neighbours, 0: off (default: "
                             "the analysis' 0; with --graph the graph's)")
    parser.add_argument("--completion-views", type=int,
                        help="turns of each accepted rock's partial completed and united (default: the analysis' 4)")
    parser.add_argument("--hull-with-observed", action=argparse.BooleanOptionalAction,
                        help="measure the hull of the completed and the observed points (default: the analysis', on)")
    parser.add_argument("--completed-std-ratio", type=float,
                        help="the completed cloud's stray-point cut before the hull, sigmas (default: the analysis')")
    parser.add_argument("--limit", type=int, help="first N piles of each type only")
    parser.add_argument("--json", type=Path, help="write the per-rock results here")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from agg_complete.core.completion import ShapeCompleter
    from tqdm import tqdm

    from agg_eval.seg3d import dataset_folders, pile_kind
    from agg_eval.stockpile import SP_LEVELS, summarise_rocks, validate_pile

    if (args.dataset is None) == (args.orbits is None):
        raise UsageError("give --dataset (simulated pile scans) or --orbits (UAV orbits), one of them")
    if args.orbits is None and (args.dense_average is not None or args.min_consistent_views is not None):
        raise UsageError("--dense-average and --min-consistent-views set the UAV orbits' reconstruction: "
                         "they need --orbits")
    if args.orbits is not None and args.graph is None:
        args.graph = Path("graphs/uav_stockpile.yaml")
    reconstruction = _graph_reconstruction(args) if args.orbits is not None else None
    folders = dataset_folders(args.dataset) if args.dataset is not None else []
    if args.dataset is not None and not folders:
        raise UsageError(f"{args.dataset}: not a piles dataset (no scene_*.npz, nor folders of them; make one with "
                         "`agg sim piles`)")
    config = analysis_config(args)
    args.sp_threshold, args.min_instance_score = config.sp_threshold, config.min_instance_score
    orbits = _orbit_folders(args.orbits) if args.orbits is not None else []
    if args.seg_set and args.segmentation != "pointgroup":
        raise UsageError(f"--seg-set sets pointgroup decoding; --segmentation is {args.segmentation}")
    segmenter = None
    if args.segmentation != "truth":
        from agg_seg3d.models.registry import make_segmenter, parse_decoding_settings

        decoding = parse_decoding_settings(args.seg_set, "--seg-set")
        segmenter = make_segmenter(args.segmentation, args.seg_weights, **decoding)
    completer = ShapeCompleter(args.weights)
    piles = []
    if orbits:
        from agg_eval.stockpile import validate_cloud

        for name, xyz, labels, records in _uav_clouds(orbits, reconstruction, args.quiet):
            piles.append(validate_cloud(name, "uav_RR3", xyz, labels, records, segmenter, completer, config))
    scenes = [(folder, scene) for folder in folders for scene in sorted(folder.glob("scene_*.npz"))[: args.limit]]
    for folder, scene in tqdm(scenes, desc="piles", unit="pile", disable=args.quiet, file=sys.stderr):
        piles.append(validate_pile(scene, pile_kind(folder), segmenter, completer, config))
    if not piles:
        raise UsageError("no pile could be evaluated")
    rocks = [rock for pile in piles for rock in pile.rocks]
    levels = sorted(set(SP_LEVELS) | {args.sp_threshold})
    print(f"{'pile':12} {'kind':10} {'truth':>6} {'inst':>6} {'matched':>8} {'accepted':>8} {'seg s':>6} {'compl s':>8}")
    for pile in piles:
        kept = sum(1 for r in pile.rocks if r.accepted)
        print(f"{pile.pile:12} {pile.kind:10} {pile.truth_rocks:6d} {pile.instances:6d} {pile.matched:8d} {kept:8d} "
              f"{pile.seconds_segment:6.1f} {pile.seconds_complete:8.1f}")
    print(f"\nanalysis settings other than the defaults: {changed_settings(config)}")
    print(f"MAPE % (MPE %) of the completed rocks matched to the truth, segmentation {args.segmentation}")
    print(f"{'SP >=':6} {'rocks':>6}" + "".join(f"{_SHORT[n]:>14}" for n in _SHORT) + f"{'vol corr':>10}")
    table = {}
    unfiltered = {}
    for kind in sorted({p.kind for p in piles}) + ["all"]:
        chosen = [r for p in piles if kind in ("all", p.kind) for r in p.rocks]
        table[kind] = summarise_rocks(chosen, levels, min_instance_score=args.min_instance_score)
        unfiltered[kind] = summarise_rocks(chosen, levels)
    for title, rows in ((f"instance score >= {args.min_instance_score:g} (the node's default filter)", table["all"]),
                        ("every matched rock, whatever its instance score", unfiltered["all"])):
        print(title)
        for row in rows:
            cells = "".join(f"{row[n + '_mape_pct']:7.1f} ({row[n + '_mpe_pct']:+5.1f})" for n in _SHORT)
            print(f"{row['sp_level']:6.2f} {row['rocks']:6d}{cells}{row['corrected_volume_mape_pct']:10.1f}")
    print("per pile type at the SP threshold:")
    for kind, rows in table.items():
        row = next(r for r in rows if r["sp_level"] == args.sp_threshold)
        print(f"  {kind:10} {row['rocks']:4d} rocks: ESD {row['equivalent_spherical_diameter_m_mape_pct']:.1f}%, volume "
              f"{row['volume_m3_mape_pct']:.1f}%, mass {row['mass_kg_mape_pct']:.1f}%")
    headline = next(r for r in table["all"] if r["sp_level"] == args.sp_threshold)
    import numpy as np

    ratios = [1 + r.errors_pct["volume_m3"] / 100 for r in rocks if r.accepted]
    if ratios:
        print(f"median completed / true volume of the accepted rocks: {np.median(ratios):.3f} "
              f"(the factor `--volume-correction {1 / np.median(ratios):.3f}` would remove it)")
    print(f"\nat SP >= {args.sp_threshold:g}, score >= {args.min_instance_score:g}: {headline['rocks']} of {len(rocks)} "
          f"matched rocks; ESD MAPE "
          f"{headline['equivalent_spherical_diameter_m_mape_pct']:.1f}%, volume MAPE {headline['volume_m3_mape_pct']:.1f}%, "
          f"mass MAPE {headline['mass_kg_mape_pct']:.1f}% (segmentation {args.segmentation}, {len(piles)} piles)")
    if args.json:
        dump_json(args.json, {"segmentation": args.segmentation, "sp_threshold": args.sp_threshold,
                              "min_instance_score": args.min_instance_score, "table": table, "unfiltered": unfiltered,
                              "piles": [asdict(p) for p in piles]})
    return 0


def _graph_node_parameters(args: argparse.Namespace, executable: str) -> dict:
    """The inline parameters of the --graph's one node running `executable`."""
    from agg_core.errors import AggError
    from agg_tools.launch.graph import inline_parameters, load_graph

    try:
        return inline_parameters(load_graph(args.graph), executable)
    except (AggError, OSError) as error:
        raise UsageError(f"--graph: {error}") from None


def _graph_reconstruction(args: argparse.Namespace):
    """ReconstructionParameters of the graph's multiview_reconstruction node (its inline
    parameters over the node's defaults), with the command line's overrides."""
    from dataclasses import fields, replace

    from agg_recon3d.core.reconstruction import ReconstructionParameters

    given = _graph_node_parameters(args, "multiview_reconstruction")
    known = {f.name for f in fields(ReconstructionParameters)}
    parameters = ReconstructionParameters(**{k: v for k, v in given.items() if k in known})
    overrides = {"dense_average": args.dense_average, "dense_min_consistent_views": args.min_consistent_views}
    parameters = replace(parameters, **{k: v for k, v in overrides.items() if v is not None})
    try:
        parameters.config()
    except ValueError as error:
        raise UsageError(f"--graph {args.graph} / --min-consistent-views: {error}") from None
    return parameters


def analysis_config(args: argparse.Namespace):
    """The StockpileConfig the piles are analysed with: the analysis' defaults, under the
    --graph's shape_completion parameters (if given), under the flags."""
    from agg_complete.core.stockpile import StockpileConfig

    settings = _graph_completion_settings(args) if args.graph is not None else {}
    given = {"sp_threshold": args.sp_threshold, "min_instance_score": args.min_instance_score,
             "clean_partial": args.clean_partial, "partial_std_ratio": args.partial_std_ratio,
             "smooth_partial_neighbours": args.smooth_partial_neighbours, "completion_views": args.completion_views,
             "hull_with_observed": args.hull_with_observed, "completed_std_ratio": args.completed_std_ratio,
             "volume_correction": args.volume_correction}
    settings.update({k: v for k, v in given.items() if v is not None})
    try:
        return StockpileConfig(**settings)
    except (TypeError, ValueError) as error:
        raise UsageError(f"completion settings{' (--graph ' + str(args.graph) + ')' if args.graph else ''}: "
                         f"{error}") from None


def changed_settings(config) -> str:
    """`config`'s fields that differ from the analysis' defaults, as the report names them."""
    from dataclasses import fields

    from agg_complete.core.stockpile import StockpileConfig

    changed = [f"{f.name}={getattr(config, f.name)}" for f in fields(StockpileConfig)
               if getattr(config, f.name) != f.default]
    return ", ".join(changed) or "none"


def _graph_completion_settings(args: argparse.Namespace) -> dict:
    """The StockpileConfig fields the graph's shape_completion node sets inline: the UAV
    orbits are analysed as the graph analyses them."""
    from dataclasses import fields

    from agg_complete.core.stockpile import StockpileConfig

    known = {f.name for f in fields(StockpileConfig)}
    return {k: v for k, v in _graph_node_parameters(args, "shape_completion").items() if k in known}


def _orbit_folders(folder: Path) -> list[Path]:
    orbits = sorted(p for p in Path(folder).glob("orbit_*") if (p / "truth.json").is_file())
    if not orbits:
        raise UsageError(f"{folder}: no orbit_*/truth.json (make UAV orbits with `agg sim orbits`)")
    return orbits


def _uav_clouds(orbits: list[Path], parameters, quiet: bool):
    """(name, reconstructed xyz in the marker frame, true rock id per point, truth records) per
    UAV orbit folder, reconstructed with the graph's settings and the scene's true marker
    distances, the points labelled by the rock meshes stored with the orbit; an orbit that
    does not reconstruct, or has no stored truth, is reported and skipped."""
    from dataclasses import replace

    from agg_core.truth import TruthError, read_stored_surfaces
    from agg_recon3d.core.reconstruction import reconstruct

    from agg_eval.recon import label_points_by_rock, load_orbit, marker_config_from_truth

    for folder in orbits:
        views, truth = load_orbit(folder, jpeg_quality=95)
        try:
            rocks = read_stored_surfaces(folder, truth).rock_meshes()
        except TruthError as error:
            print(f"{folder.name}: skipped: {error}", file=sys.stderr)
            continue
        base = parameters.config()
        config = replace(base, markers=marker_config_from_truth(truth, base.markers))
        reconstruction = reconstruct(views, config)
        if not reconstruction.ok:
            print(f"{folder.name}: not reconstructed: {reconstruction.message}", file=sys.stderr)
            continue
        labels = label_points_by_rock(reconstruction.xyz, truth, rocks)
        if not quiet:
            print(f"{folder.name}: {len(reconstruction.sfm.registered)}/{len(views)} registered, "
                  f"{len(reconstruction.xyz)} points, {int((labels > 0).sum())} on a true rock", file=sys.stderr)
        yield f"uav_{folder.name.removeprefix('orbit_')}", reconstruction.xyz, labels, truth["instances"]
