"""Stockpile-photo instance segmentation against labelled photos, a dataset from `agg sim
images` or a COCO file of real photos (`--coco`, the rock categories by `--category`, the
rest not-rock; `--split` a fixed list of its photos): per image and averaged, the seed's
completeness (matched at IoU >= 0.5 over the ground truth) and precision (mean IoU of the
matched), COCO mask AP and AP50, and the error of the median size (ESD) of instances clear
of the border; `--overlays` draws each photo's truth and predictions.

    agg sim images --out data/images_test --scenes 4 --seed 100
    agg eval seg2d --dataset data/images_test --model watershed
    agg eval seg2d --coco ../shared/data/real-rocks/annotations.json --category roca \
        --split datasets/real-rocks/val.txt --overlays out/real_val
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agg_core.errors import UsageError
from agg_core.jsonio import dump_json
from agg_core.labelled_photos import add_coco_arguments, coco_datasets_from_arguments, sim_dataset
from agg_segment2d.models.registry import RUNTIMES, SEGMENTERS
from agg_tools.cli.evaluate import add_dataset_arguments

HELP = "2D instance segmentation of stockpile photos against the truth of an images dataset"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_dataset_arguments(parser, made_by="agg sim images", models=SEGMENTERS, unit="images", dataset_required=False)
    add_coco_arguments(parser)
    parser.add_argument("--overlays", type=Path, metavar="DIR", help="one PNG per photo here: truth outlined green "
                        "(found) or yellow (missed), predictions blue (matched) or red (matching no rock)")
    parser.add_argument("--weights", type=Path, help="unet/maskrcnn: weights from `agg train seg2d` "
                        "(default: the committed ones)")
    parser.add_argument("--score-threshold", type=float, help="maskrcnn: confidence kept (default: the seed's 0.7)")
    parser.add_argument("--seed-h", type=float, help="unet: prominence of the distance maxima that seed rocks "
                        "(default: the weights' setting; tune it on a validation split, not the test split)")
    parser.add_argument("--min-score", type=float, help="unet: rocks with a lower mean foreground probability "
                        "are dropped (default 0.8, or the weights' own setting)")
    parser.add_argument("--grow-px", type=int, help="unet: rocks grown by this many photo pixels into the "
                        "background after decoding (default: the weights' setting; 0: as decoded)")
    parser.add_argument("--convex-fill", action=argparse.BooleanOptionalAction, default=None,
                        help="unet: rocks filled out to their convex hulls over the background (default: the "
                             "weights' setting)")
    parser.add_argument("--boundary-weight", type=float, help="unet: the split between touching rocks follows "
                        "the distance minus this much of the boundary probability (default: the weights' setting)")
    parser.add_argument("--merge-below-boundary", type=float, help="unet: touching rocks whose shared border has a "
                        "lower mean boundary probability are one rock (0: never; default: the weights' setting)")
    parser.add_argument("--smooth-px", type=float, help="unet: rock outlines smoothed by a Gaussian of this sigma in "
                        "photo pixels before the convex fill (0: as decoded; default: the weights' setting)")
    parser.add_argument("--min-side-px", type=int, help="unet: photos with a shorter side are enlarged to it for the "
                        "network (0: never; default: the weights' setting, 720 for the committed ones)")
    parser.add_argument("--shrink-side-px", type=int, help="unet: photos with a longer short side are shrunk to it "
                        "for the network and labelled at their own size (0: never; default: the weights' setting, 1024 "
                        "for the committed ones)")
    parser.add_argument("--flip-average", action="store_true", help="unet: average the network's outputs with "
                        "those of the photo mirrored left to right (a second pass; the node's flip_average)")
    parser.add_argument("--min-visible-fraction", type=float, default=0.0, metavar="F",
                        help="truth: only rocks with at least this share of themselves in view, as the seed's "
                        "labelling leaves out highly occluded ones (a prediction of a left-out rock is ignored; "
                        "0, the default: every rock of 30 px and up; docs/results.md reports 1/3 beside it)")
    parser.add_argument("--runtime", choices=RUNTIMES, default="auto", help="unet: how the "
                        "network runs (auto: ONNX Runtime on a CPU when installed, else torch; the node's runtime)")


def run(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from agg_segment2d.models.registry import make_segmenter
    from tqdm import tqdm

    from agg_eval.seg2d import evaluate_images, summarise_by_size, summarise_images

    coco = coco_datasets_from_arguments(args)
    if bool(coco) == (args.dataset is not None):
        raise UsageError("give the photos to evaluate: --dataset DIR (from `agg sim images`) or --coco ANNOTATIONS.json")
    photos = coco[0] if coco else sim_dataset(args.dataset)
    if not 0.0 <= args.min_visible_fraction <= 1.0:
        raise UsageError(f"--min-visible-fraction {args.min_visible_fraction}: a share, from 0 to 1")
    # each option belongs to its model (agg_segment2d.models.registry); one given to another is refused there
    segmenter = make_segmenter(args.model, args.weights, score_threshold=args.score_threshold,
                               min_side_px=args.min_side_px, shrink_side_px=args.shrink_side_px,
                               min_score=args.min_score, seed_h=args.seed_h, grow_px=args.grow_px,
                               convex_fill=args.convex_fill, boundary_weight=args.boundary_weight,
                               merge_below_boundary=args.merge_below_boundary, smooth_px=args.smooth_px,
                               flip_average=args.flip_average,
                               runtime=args.runtime)
    with tqdm(desc="images", unit="image", disable=args.quiet, file=sys.stderr) as bar:
        results = evaluate_images(photos, segmenter, limit=args.limit, min_visible_fraction=args.min_visible_fraction,
                                  overlays=args.overlays, progress=bar.update)
    width = max([28, *(len(r.file_name) for r in results)])
    print(f"{'image':{width}} {'truth':>6} {'pred':>6} {'complete':>9} {'precision':>9} {'AP':>6} {'AP50':>6} {'D50 err %':>9}")
    for r in results:
        print(f"{r.file_name:{width}} {r.ground_truth:6d} {r.predicted:6d} {100 * r.completeness:8.1f}% {100 * r.precision:8.1f}% "
              f"{100 * r.ap:5.1f} {100 * r.ap50:5.1f} {r.d50_error_pct:+9.1f}")
    summary = summarise_images(results)
    runtime = f" ({segmenter.runtime})" if hasattr(segmenter, "runtime") else ""
    print(f"{args.model}{runtime} on {summary['images']} images: "
          f"completeness {100 * summary['completeness']:.1f}%, precision "
          f"{100 * summary['precision']:.1f}%, mask AP {100 * summary['ap']:.1f}, AP50 {100 * summary['ap50']:.1f}, "
          f"|D50 error| {summary['d50_abs_error_pct']:.1f}%")
    print(f"  photos: {photos.name} ({photos.kind})")
    print("  truth: rocks of 30 px and up" + (f" with at least {args.min_visible_fraction:.2f} of themselves in view"
                                              if args.min_visible_fraction > 0 else ""))
    if summary["ball_measurable"] or summary["ball_false"]:
        print(f"  calibration ball: found in {summary['ball_found']} of {summary['ball_measurable']} photos with it fully in "
              f"view, {summary['ball_false']} false, |diameter error| {summary['ball_abs_diameter_error_pct']:.1f}%")
    paths = sorted({r.camera.split("_")[0] for r in results if r.camera})
    if len(paths) > 1:
        for path in paths:
            part = summarise_images([r for r in results if r.camera.split("_")[0] == path])
            print(f"  {path:10s} {part['images']:3d} images: completeness {100 * part['completeness']:.1f}%, precision "
                  f"{100 * part['precision']:.1f}%, AP {100 * part['ap']:.1f}, AP50 {100 * part['ap50']:.1f}")
    by_size = summarise_by_size(results)
    print("  by truth size: " + "; ".join(
        f"{row['min_px']}-{'' if row['max_px'] == float('inf') else int(row['max_px'])} px: {row['rocks']} rocks, "
        f"{100 * row['matched']:.0f}% matched, IoU {row['matched_iou']:.2f}" for row in by_size if row["rocks"]))
    if args.json:
        dump_json(args.json, {"model": args.model, "photos": photos.name,
                              "min_visible_fraction": args.min_visible_fraction, "summary": summary,
                              "by_size": by_size, "images": [asdict(r) for r in results]})
    return 0
