"""Shape completion against a shape-pair dataset's truth (seed ch. 9): L1 Chamfer distance and
the MAPE of ESD, a, b, c, 3D FER, surface area and volume of the completed rocks, on the val
split (new views of known rocks) or the test split (rocks never trained on).

    agg sim pairs --out data/pairs --shapes 60 --seed 500
    agg eval completion --dataset data/pairs --split val
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agg_complete.core.stockpile import StockpileConfig
from agg_core.errors import UsageError
from agg_core.jsonio import dump_json
from agg_tools.cli.evaluate import add_dataset_arguments

HELP = "3D shape completion against the truth of a shape-pair dataset (Chamfer, morphology MAPE)"

_SHORT = {"equivalent_spherical_diameter_m": "ESD", "shortest_dimension_m": "a", "intermediate_dimension_m": "b",
          "longest_dimension_m": "c", "flat_elongated_ratio": "FER", "surface_area_m2": "area", "volume_m3": "volume"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_dataset_arguments(parser, made_by="agg sim pairs", models=("snowflake",), unit="pairs")
    parser.add_argument("--split", default="val", choices=("train", "val", "test"))
    parser.add_argument("--weights", type=Path, help="completion weights (default: the committed file)")
    parser.add_argument("--views", type=int, default=StockpileConfig.completion_views,
                        help="turns of each partial about the vertical completed and united (default: the "
                             "stockpile analysis' %(default)s; 1: the network's single output)")
    parser.add_argument("--hull-with-observed", action=argparse.BooleanOptionalAction,
                        default=StockpileConfig.hull_with_observed,
                        help="measure the hull of the completed and the partial's points, as the stockpile "
                             "analysis does (default: %(default)s)")
    parser.add_argument("--completed-std-ratio", type=float, default=StockpileConfig.completed_std_ratio,
                        help="the completed cloud's stray-point cut before the hull, sigmas (default: the stockpile "
                             "analysis' %(default)s)")


def summary_table(summary: dict) -> str:
    names = list(_SHORT)
    lines = [f"{'':22}" + "".join(f"{_SHORT[n]:>8}" for n in names)]
    for prefix, against in (("", "complete cloud"), ("mesh_", "library mesh")):
        for kind in ("mape", "mpe"):
            label = f"{kind.upper()} % vs {against}"
            lines.append(f"{label:22}" + "".join(f"{summary[prefix + n + '_' + kind + '_pct']:8.2f}" for n in names))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from agg_complete.core.completion import ShapeCompleter
    from agg_complete.models.training import pair_files
    from tqdm import tqdm

    from agg_eval.completion import evaluate_pairs, summarise_pairs, truth_morphologies

    try:                  # the same bounds as the stockpile analysis' completion_views
        StockpileConfig(completion_views=args.views, completed_std_ratio=args.completed_std_ratio)
    except ValueError as error:
        raise UsageError(f"--views / --completed-std-ratio: {error}") from None
    files = pair_files(args.dataset, args.split)[: args.limit]
    completer = ShapeCompleter(args.weights)
    truths = truth_morphologies(args.dataset)
    with tqdm(total=len(files), desc="pairs", unit="pair", disable=args.quiet, file=sys.stderr) as bar:
        results = evaluate_pairs(files, completer, truths, views=args.views,
                                 hull_with_observed=args.hull_with_observed, std_ratio=args.completed_std_ratio,
                                 progress=bar.update)
    summary = summarise_pairs(results)
    print(f"split {args.split}: {summary['pairs']} pairs of {summary.get('shapes', 0)} rocks, "
          f"{completer.output_points} completed points x {args.views} view(s)"
          f"{', hull with the partial' if args.hull_with_observed else ''}")
    print(summary_table(summary))
    print(f"Chamfer L1 {summary['chamfer_mm']:.3f} mm; worst index MAPE {max(summary[n + '_mape_pct'] for n in _SHORT):.2f}% "
          f"vs the complete cloud, {max(summary['mesh_' + n + '_mape_pct'] for n in _SHORT):.2f}% vs the mesh")
    if summary["pairs"]:
        print("3D FER against the complete cloud, where its error comes from: MAPE "
              f"{summary['flat_elongated_ratio_mape_pct']:.2f}% in each rock's own minimum box; "
              f"{summary['fer_in_truth_box_mape_pct']:.2f}% (MPE "
              f"{summary['fer_in_truth_box_mpe_pct']:+.2f}%) along the complete cloud's box axes (the shape's part; the "
              "rest is the completed rock's box turning to another orientation)")
        print("  by sensors seeing the partial (of 16): " + "; ".join(
            f"{count}: {row['mape_pct']:.2f}% (MPE {row['mpe_pct']:+.2f}%, {row['pairs']} pairs)"
            for count, row in summary["fer_by_sensors"].items()))
    if args.json:
        dump_json(args.json, {"split": args.split, "weights": str(completer.weights), "views": args.views,
                              "completed_std_ratio": args.completed_std_ratio,
                              "hull_with_observed": args.hull_with_observed, "summary": summary,
                              "pairs": [asdict(r) for r in results]})
    return 0
