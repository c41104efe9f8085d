"""Train the stockpile PointGroup on `agg sim piles` datasets (give --dataset once per folder,
e.g. one RR3, one RR4 and one mix folder). Checkpoints every epoch to OUT.ckpt and resumes
from it when run again; the final float16 weights go to OUT with the settings and the loss
history. The committed weights' exact command is in docs/training.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agg_core.errors import UsageError

HELP = "train the stockpile-cloud PointGroup (resumable; CUDA when present)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dataset", required=True, type=Path, action="append",
                        help="folder written by `agg sim piles` (repeat for several)")
    parser.add_argument("--out", required=True, type=Path, help="weights file to write (.pt)")
    parser.add_argument("--epochs", type=int, default=40)
    parser.add_argument("--learning-rate", type=float, default=2e-3, help="AdamW")
    parser.add_argument("--warmup", type=int, default=50, help="linear learning-rate warm-up (steps)")
    parser.add_argument("--voxel", type=float, default=0.015, help="voxel size (m)")
    parser.add_argument("--widths", default="16,32,48,64,96", help="backbone channels per U-Net level")
    parser.add_argument("--limit", type=int, help="first N scenes only (tiny runs)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--score-only", action="store_true",
                        help="fine-tune only the ScoreNet of --init on the decoding's own proposals (IoU targets)")
    parser.add_argument("--init", type=Path, help="weights to start from (with --score-only)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from agg_seg3d.models.pointgroup import PointGroupConfig
    from agg_seg3d.models.training import TrainConfig, pile_files, train

    missing = [str(d) for d in args.dataset if not list(d.glob("scene_*.npz"))]
    if missing:
        raise UsageError(f"{', '.join(missing)}: not a piles dataset (no scene_*.npz; make one with `agg sim piles`)")
    try:
        widths = tuple(int(w) for w in args.widths.split(","))
    except ValueError:
        raise UsageError(f"--widths {args.widths!r}: give comma-separated integers, e.g. 16,32,48,64,96") from None
    if args.score_only and args.init is None:
        raise UsageError("--score-only fine-tunes existing weights: give --init WEIGHTS (e.g. the committed file)")
    if args.init is not None and not args.init.is_file():
        raise UsageError(f"--init {args.init}: no such weights file")
    if args.init is not None and not args.score_only:
        raise UsageError("--init is for --score-only; full training starts from scratch")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    config = TrainConfig(epochs=args.epochs, learning_rate=args.learning_rate, warmup_steps=args.warmup,
                         seed=args.seed, limit_scenes=args.limit, score_only=args.score_only)
    model = PointGroupConfig(voxel_m=args.voxel, widths=widths)
    metadata = train(args.dataset, args.out, config, model, init=args.init, progress=not args.quiet)
    print(f"wrote {args.out}: {len(pile_files(args.dataset)[: args.limit])} scenes, {len(metadata['history'])} epochs, "
          f"last loss {metadata['history'][-1]['loss']:.3f} ({metadata['device']})")
    return 0
