"""Train a stockpile-photo instance model (the distance U-Net, or the seed's Mask R-CNN) on
labelled photos: `agg sim images` datasets (--dataset), COCO files of real photos (--coco, with
--category and a --split list), or both mixed in a stated share (--real-share). Checkpoints
every epoch to OUT.ckpt and resumes from it when run again; the final float16 weights (under
50 MB) go to OUT with the command's settings and the loss history (and, with --init, the stage
before). The committed weights' exact commands are in docs/training.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agg_core.errors import ExitCode, UsageError
from agg_core.labelled_photos import add_coco_arguments, coco_datasets_from_arguments, sim_dataset

HELP = "train a stockpile-photo instance model (unet or maskrcnn)"

#: per architecture: epochs, batch, learning rate, crop, crops per image
DEFAULTS = {"unet": (8, 8, 2e-3, 256, 4), "maskrcnn": (24, 2, 0.01, 512, 1)}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dataset", type=Path, nargs="+", default=[],
                        help="folder(s) written by `agg sim images` (several: their photos together)")
    add_coco_arguments(parser, several=True)
    parser.add_argument("--real-share", type=float, metavar="S",
                        help="with both --dataset and --coco: this share of each epoch's samples from the COCO "
                        "photos (default: every photo crops-per-image times, whatever its source)")
    parser.add_argument("--inference-scale", action="store_true",
                        help="unet: present each photo at the size the node's network will see it (the weights' "
                        "min_side_px / shrink_side_px: a 250 px belt photo enlarged to 720 px) before the random "
                        "rescale")
    parser.add_argument("--out", required=True, type=Path, help="weights file to write (.pt)")
    parser.add_argument("--architecture", choices=sorted(DEFAULTS), default="unet")
    parser.add_argument("--epochs", type=int, help="default: unet 8, maskrcnn 24; 0 with --init: the network "
                        "as it is, re-saved with the decoding settings given (--min-score, --grow-px, ...)")
    parser.add_argument("--batch-size", type=int, help="default: unet 8, maskrcnn 2")
    parser.add_argument("--learning-rate", type=float, help="default: unet 2e-3 (AdamW), maskrcnn 0.01 (SGD)")
    parser.add_argument("--crop", type=int, help="training crop size (px); default: unet 256, maskrcnn 512")
    parser.add_argument("--crops-per-image", type=int, help="samples per image per epoch; default: unet 4, maskrcnn 1")
    parser.add_argument("--warmup", type=int, default=300, help="linear learning-rate warm-up (steps)")
    parser.add_argument("--dice-weight", type=float, default=0.0,
                        help="unet: a soft Dice loss on the rock-or-ball probability added with this weight "
                             "(default 0: cross-entropy alone)")
    parser.add_argument("--init", type=Path,
                        help="go on from these saved weights of --architecture (their model settings; "
                             "fresh optimiser and schedule)")
    parser.add_argument("--min-size", type=int, default=512,
                        help="maskrcnn: resize (short side, px); with --init the saved weights' own size is kept")
    parser.add_argument("--seed-h", type=float,
                        help="unet: the decoding's seed prominence saved with the weights (default: 0.06, or "
                             "the --init weights' own); choose it on a validation split with `agg eval seg2d "
                             "--seed-h`. Decoding only: training is the same, so re-running a finished command "
                             "with it re-saves the weights at once")
    parser.add_argument("--min-side-px", type=int,
                        help="unet: photos with a shorter side are enlarged to it for the network, saved with "
                             "the weights like --seed-h (default: 720, or the --init weights' own; 0: never)")
    parser.add_argument("--min-score", type=float,
                        help="unet: rocks with a lower mean foreground probability are dropped, saved with the "
                             "weights like --seed-h (default: 0.8, or the --init weights' own)")
    parser.add_argument("--grow-px", type=int,
                        help="unet: rocks grown by this many photo pixels into the background after decoding, "
                             "saved with the weights like --seed-h (default: 0, or the --init weights' own)")
    parser.add_argument("--convex-fill", action=argparse.BooleanOptionalAction, default=None,
                        help="unet: rocks filled out to their convex hulls over the background after decoding, saved "
                             "with the weights (default: off, or the --init weights' own)")
    parser.add_argument("--boundary-weight", type=float,
                        help="unet: the split between touching rocks follows the distance minus this much of the "
                             "boundary probability, saved with the weights (default: 0, or the --init weights' own)")
    parser.add_argument("--merge-below-boundary", type=float,
                        help="unet: touching rocks whose shared border has a lower mean boundary probability are "
                             "one rock, saved with the weights (default: 0, never, or the --init weights' own)")
    parser.add_argument("--smooth-px", type=float,
                        help="unet: rock outlines smoothed by a Gaussian of this sigma (photo pixels) before the "
                             "convex fill, saved with the weights (default: 0, or the --init weights' own)")
    parser.add_argument("--scale-range", type=float, nargs=2, metavar=("LOW", "HIGH"), default=(0.75, 1.35),
                        help="random rescale of each photo before cropping (default 0.75 1.35)")
    parser.add_argument("--widen", type=int, nargs="+", metavar="WIDTH",
                        help="unet with --init: widen the saved network to these channel widths, one per level "
                        "(the same function in a larger network, Net2Net) before training goes on")
    parser.add_argument("--limit", type=int, help="first N images only (tiny runs)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from agg_segment2d.models.maskrcnn import MaskRCNNConfig
    from agg_segment2d.models.registry import UNetOptions
    from agg_segment2d.models.training import TrainConfig, train
    from agg_segment2d.models.unet import UNetConfig

    sources = [sim_dataset(folder) for folder in args.dataset] + coco_datasets_from_arguments(args, several=True)
    if not sources:
        raise UsageError("no photos to train on: --dataset DIR (from `agg sim images`) and/or --coco ANNOTATIONS.json")
    if args.real_share is not None and (not args.dataset or not args.coco or not 0 < args.real_share < 1):
        raise UsageError(f"--real-share {args.real_share}: a share between 0 and 1, with both --dataset and --coco")
    if args.inference_scale and args.architecture != "unet":
        raise UsageError("--inference-scale: a unet setting")
    if args.init is not None and not args.init.is_file():
        raise UsageError(f"--init {args.init}: no such file")
    # the decoding settings stored with the weights: checked by the options a user sets on a
    # loaded model (UNetOptions), so the ranges have one source
    decoding = {key: value for key, value in (("seed_h", args.seed_h), ("min_side_px", args.min_side_px),
                                              ("min_score", args.min_score), ("grow_px", args.grow_px),
                                              ("convex_fill", args.convex_fill),
                                              ("boundary_weight", args.boundary_weight),
                                              ("merge_below_boundary", args.merge_below_boundary),
                                              ("smooth_px", args.smooth_px))
                if value is not None}
    if decoding and args.architecture != "unet":
        raise UsageError(f"{', '.join('--' + key.replace('_', '-') for key in decoding)}: unet settings")
    try:
        UNetOptions(**decoding)
    except ValueError as error:
        raise UsageError(f"--{str(error).replace('_', '-')}") from None
    if args.dice_weight and (args.architecture != "unet" or args.dice_weight < 0):
        raise UsageError(f"--dice-weight {args.dice_weight}: a unet setting, 0 or more")
    if args.epochs is not None and (args.epochs < 0 or (args.epochs == 0 and args.init is None)):
        raise UsageError(f"--epochs {args.epochs}: a positive count, or 0 with --init (a re-save with new decoding)")
    if args.widen and (args.architecture != "unet" or args.init is None):
        raise UsageError("--widen: a unet going on from saved weights (--init) only")
    low, high = args.scale_range
    if not 0 < low <= high:
        raise UsageError(f"--scale-range {low} {high}: two positive factors, the first not above the second")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    epochs, batch, rate, crop, crops = DEFAULTS[args.architecture]
    pick = lambda given, default: default if given is None else given      # noqa: E731
    config = TrainConfig(architecture=args.architecture, epochs=pick(args.epochs, epochs),
                         batch_size=pick(args.batch_size, batch), learning_rate=pick(args.learning_rate, rate),
                         crop_px=pick(args.crop, crop), crops_per_image=pick(args.crops_per_image, crops),
                         scale_range=(low, high), warmup_steps=args.warmup, seed=args.seed, limit_images=args.limit,
                         real_share=args.real_share, inference_scale=args.inference_scale,
                         dice_weight=args.dice_weight)
    if args.architecture == "maskrcnn":
        model = MaskRCNNConfig(min_size=args.min_size, max_size=max(args.min_size, int(args.min_size * 1.5)))
    else:
        model = UNetConfig()
    metadata = train(sources, args.out, config, model, init=args.init, decoding=decoding,
                     widen_to=tuple(args.widen) if args.widen else None, progress=not args.quiet)
    if not metadata["history"]:
        print(f"wrote {args.out}: the network of {args.init}, not trained further, with its decoding "
              f"{', '.join(f'{k} {v}' for k, v in decoding.items()) or 'unchanged'}")
        return ExitCode.OK
    print(f"wrote {args.out}: {len(metadata['history'])} epochs, last loss {metadata['history'][-1]['loss']:.3f} "
          f"({metadata['device']})")
    return ExitCode.OK
