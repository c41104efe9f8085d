"""Stockpile-cloud instance segmentation against the truth of `agg sim piles` datasets: per
pile, per pile type and averaged, the seed's completeness and IoU AP (matched at IoU >= 0.5
of axis-aligned boxes), the same with point-mask IoU, and AP / AP50 on point masks.

    agg sim piles --out data/piles_test/RR3 --count 4 --seed 100 --mix RR3
    agg eval seg3d --dataset data/piles_test --model pointgroup     # a folder of pile types
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agg_core.errors import UsageError
from agg_core.jsonio import dump_json
from agg_tools.cli.evaluate import add_dataset_arguments

HELP = "3D instance segmentation of stockpile clouds against the truth of a piles dataset"
MODELS = ("pointgroup", "geometric")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_dataset_arguments(parser, made_by="agg sim piles", models=MODELS, unit="piles")
    parser.add_argument("--weights", type=Path, help="pointgroup weights (default: the committed file)")
    parser.add_argument("--radius", type=float, help="pointgroup clustering radius (m)")
    parser.add_argument("--extra-radii", help="pointgroup: more clustering radii, comma-separated (m; 'none': only --radius)")
    parser.add_argument("--min-neighbours", type=int, help="pointgroup: neighbours a shifted point needs to grow a cluster")
    parser.add_argument("--body-radius", type=float, help="pointgroup: keep each rock's largest part at this radius (m; 0 off)")
    parser.add_argument("--score-threshold", type=float, help="pointgroup proposal score kept")
    parser.add_argument("--nms-iou", type=float, help="pointgroup NMS overlap")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="pointgroup: any other decoding setting, e.g. lift_radius_m=0 or "
                             "extra_shifted_neighbours=none (repeatable; a tuple comma-separated)")


def _row(label: str, s: dict) -> str:
    return (f"{label:14} {100 * s['box_completeness']:9.1f}% {100 * s['box_iou_ap']:9.1f}% "
            f"{100 * s['point_completeness']:8.1f}% {100 * s['point_iou_ap']:8.1f}% {100 * s['point_ap']:6.1f} "
            f"{100 * s['point_ap50']:6.1f} {s['seconds']:6.2f}")


def run(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from agg_seg3d.models.registry import make_segmenter, parse_decoding_settings
    from tqdm import tqdm

    from agg_eval.seg3d import dataset_folders, evaluate_piles, summarise_by_kind, summarise_piles

    if not dataset_folders(args.dataset):
        raise UsageError(f"{args.dataset}: not a piles dataset (no scene_*.npz, nor folders of them; make one with "
                         "`agg sim piles`)")
    extra = None
    if args.extra_radii:
        try:
            extra = () if args.extra_radii == "none" else tuple(float(r) for r in args.extra_radii.split(","))
        except ValueError:
            raise UsageError(f"--extra-radii {args.extra_radii!r}: comma-separated metres, e.g. 0.015,0.03") from None
    decoding = {"cluster_radius_m": args.radius, "extra_shifted_radii_m": extra, "min_shifted_neighbours": args.min_neighbours,
                "body_radius_m": args.body_radius, "score_threshold": args.score_threshold, "nms_iou": args.nms_iou}
    if args.model == "pointgroup":
        decoding.update(parse_decoding_settings(args.set))
    segmenter = make_segmenter(args.model, args.weights, **(decoding if args.model == "pointgroup" else {}))
    with tqdm(desc="piles", unit="pile", disable=args.quiet, file=sys.stderr) as bar:
        results = evaluate_piles(args.dataset, segmenter, limit=args.limit, progress=bar.update)
    header = f"{'':14} {'box compl':>10} {'box IoU AP':>10} {'pt compl':>9} {'pt IoU AP':>9} {'AP':>6} {'AP50':>6} {'s':>6}"
    print(f"{'pile':22} {'points':>8} {'truth':>6} {'pred':>6} " + header[15:])
    for r in results:
        print(f"{r.scene:22} {r.points:8d} {r.ground_truth:6d} {r.predicted:6d} " + _row("", asdict(r))[15:])
    by_kind = summarise_by_kind(results)
    summary = summarise_piles(results)
    print(header)
    for kind, scores in by_kind.items():
        print(_row(kind, scores))
    print(_row("average", summary))
    print(f"{args.model} on {len(results)} piles: completeness {100 * summary['box_completeness']:.1f}%, IoU AP "
          f"{100 * summary['box_iou_ap']:.1f}% (boxes); {100 * summary['point_completeness']:.1f}% / "
          f"{100 * summary['point_iou_ap']:.1f}% (point masks), AP {100 * summary['point_ap']:.1f}, AP50 "
          f"{100 * summary['point_ap50']:.1f}; {summary['seconds']:.2f} s per pile")
    if args.json:
        dump_json(args.json, {"model": args.model, "summary": summary, "by_kind": by_kind,
                              "piles": [asdict(r) for r in results]})
    return 0
