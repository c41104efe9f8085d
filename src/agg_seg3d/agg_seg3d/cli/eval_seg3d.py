"""Stockpile-cloud instance segmentation against a dataset from `agg sim piles`: per pile and
averaged, the seed's completeness and IoU AP (matched at IoU >= 0.5 of axis-aligned boxes),
and the same with point-mask IoU.

    agg sim piles --out data/piles_test --count 10 --seed 100
    agg eval seg3d --dataset data/piles_test --model geometric
"""

from __future__ import annotations

import argparse
import sys

from agg_core.cli.evaluate import add_dataset_arguments
from agg_core.errors import UsageError
from agg_core.jsonio import dump_json

HELP = "3D instance segmentation of stockpile clouds against the truth of a piles dataset"
MODELS = ("geometric",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_dataset_arguments(parser, made_by="agg sim piles", models=MODELS, unit="piles")


def run(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from tqdm import tqdm

    from agg_seg3d.core.evaluation import evaluate_piles, summarise_piles
    from agg_seg3d.core.geometric import GeometricSegmenter

    if not list(args.dataset.glob("scene_*.npz")):
        raise UsageError(f"{args.dataset}: not a piles dataset (no scene_*.npz; make one with `agg sim piles`)")
    with tqdm(desc="piles", unit="pile", disable=args.quiet, file=sys.stderr) as bar:
        results = evaluate_piles(args.dataset, GeometricSegmenter(), limit=args.limit, progress=bar.update)
    print(f"{'pile':12} {'points':>8} {'truth':>6} {'pred':>6} {'box compl':>10} {'box IoU AP':>10} "
          f"{'pt compl':>9} {'pt IoU AP':>9} {'s':>6}")
    for r in results:
        print(f"{r.scene:12} {r.points:8d} {r.ground_truth:6d} {r.predicted:6d} {100 * r.box_completeness:9.1f}% "
              f"{100 * r.box_iou_ap:9.1f}% {100 * r.point_completeness:8.1f}% {100 * r.point_iou_ap:8.1f}% {r.seconds:6.2f}")

    summary = summarise_piles(results)
    print(f"{args.model} on {len(results)} piles: completeness {100 * summary['box_completeness']:.1f}%, IoU AP "
          f"{100 * summary['box_iou_ap']:.1f}% (boxes); {100 * summary['point_completeness']:.1f}% / "
          f"{100 * summary['point_iou_ap']:.1f}% (point masks); {summary['seconds']:.2f} s per pile")
    if args.json:
        dump_json(args.json, {"model": args.model, "summary": summary, "piles": [asdict(r) for r in results]})
    return 0
