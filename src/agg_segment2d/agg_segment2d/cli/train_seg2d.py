"""Train the stockpile Mask R-CNN on an `agg sim images` dataset. Checkpoints every epoch to
OUT.ckpt and resumes from it when run again; the final float16 weights (under 50 MB) go to
OUT with the command's settings and the loss history.

    agg sim images --out data/images_train --scenes 40 --seed 1
    agg train seg2d --dataset data/images_train --out models/seg2d_maskrcnn.pt --epochs 24
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agg_core.errors import UsageError

HELP = "train the stockpile-photo Mask R-CNN"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dataset", required=True, type=Path, help="folder written by `agg sim images`")
    parser.add_argument("--out", required=True, type=Path, help="weights file to write (.pt)")
    parser.add_argument("--epochs", type=int, default=24)
    parser.add_argument("--batch-size", type=int, default=2)
    parser.add_argument("--learning-rate", type=float, default=0.01)
    parser.add_argument("--crop", type=int, default=512, help="training crop size (px)")
    parser.add_argument("--min-size", type=int, default=512, help="Mask R-CNN resize (short side, px)")
    parser.add_argument("--limit", type=int, help="first N images only (tiny runs)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from agg_segment2d.models.maskrcnn import MaskRCNNConfig
    from agg_segment2d.models.training import TrainConfig, train

    if not (args.dataset / "annotations.json").is_file():
        raise UsageError(f"{args.dataset}: not an images dataset (no annotations.json; make one with `agg sim images`)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    config = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, learning_rate=args.learning_rate,
                         crop_px=args.crop, seed=args.seed, limit_images=args.limit)
    model = MaskRCNNConfig(min_size=args.min_size, max_size=max(args.min_size, int(args.min_size * 1.5)))
    metadata = train(args.dataset, args.out, config, model, progress=not args.quiet)
    print(f"wrote {args.out}: {len(metadata['history'])} epochs, last loss {metadata['history'][-1]['loss']:.3f} "
          f"({metadata['device']})")
    return 0
