"""Train the completion SnowflakeNet on an `agg sim pairs` dataset (its train split).
Checkpoints every epoch to OUT.ckpt and resumes from it when run again; the final float16
weights go to OUT with the settings and the loss history. The committed weights' exact
command is in docs/training.md.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

HELP = "train the shape-completion SnowflakeNet (resumable; CUDA when present)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dataset", required=True, type=Path, help="folder written by `agg sim pairs`")
    parser.add_argument("--out", required=True, type=Path, help="weights file to write (.pt)")
    parser.add_argument("--preset", choices=("cpu", "seed"), default="cpu",
                        help="network size: cpu (2,048 output points) or seed (the seed's 16,384)")
    parser.add_argument("--output-factors", help="SPD split factors, e.g. 1,4,8 (overrides the preset's)")
    parser.add_argument("--epochs", type=int, default=20)
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--learning-rate", type=float, default=1e-3, help="AdamW")
    parser.add_argument("--warmup", type=int, default=100, help="linear learning-rate warm-up (steps)")
    parser.add_argument("--init", type=Path,
                        help="go on from these saved weights (their architecture, so no --output-factors; "
                             "--preset is ignored; fresh optimiser and schedule)")
    parser.add_argument("--support-weight", type=float, default=0.0,
                        help="weight of the support-function (hull extent) term beside the Chamfer loss (0: off)")
    parser.add_argument("--limit", type=int, help="first N training pairs only (tiny runs)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from agg_core.errors import UsageError

    from agg_complete.models.snowflake import PRESETS
    from agg_complete.models.training import TrainConfig, train

    model = PRESETS[args.preset]
    if args.output_factors:
        try:
            model = replace(model, up_factors=tuple(int(f) for f in args.output_factors.split(",")))
        except ValueError:
            raise UsageError(f"--output-factors {args.output_factors!r}: give comma-separated integers, e.g. 1,4,8") from None
    args.out.parent.mkdir(parents=True, exist_ok=True)
    config = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, learning_rate=args.learning_rate,
                         warmup_steps=args.warmup, seed=args.seed, limit_pairs=args.limit,
                         support_weight=args.support_weight)
    if args.init is not None and not args.init.is_file():
        raise UsageError(f"--init {args.init}: no such file")
    if args.init is not None and args.output_factors:
        raise UsageError("--output-factors with --init: the saved weights fix the architecture")
    metadata = train(args.dataset, args.out, config, model, init=args.init, progress=not args.quiet)
    print(f"wrote {args.out}: {metadata['train_pairs']} pairs, {len(metadata['history'])} epochs, "
          f"last loss {metadata['history'][-1]['loss']:.4f} ({metadata['device']})")
    return 0
