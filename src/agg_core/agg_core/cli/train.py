"""`agg train WHAT ...`: training commands; each package contributes its models through the
`agg.train` entry point group (HELP, add_arguments, run), e.g.

    agg train seg2d --dataset data/images_train --out models/seg2d_maskrcnn.pt
"""

from __future__ import annotations

import argparse
from importlib import metadata

HELP = "train a model (resumable; uses a CUDA GPU when present)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    trainers = parser.add_subparsers(dest="train_what", metavar="WHAT", required=True)
    for entry in sorted(metadata.entry_points(group="agg.train"), key=lambda e: e.name):
        module = entry.load()
        sub = trainers.add_parser(entry.name, help=module.HELP, description=module.__doc__,
                                  formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(sub)
        sub.set_defaults(train_run=module.run)


def run(args: argparse.Namespace) -> int:
    return int(args.train_run(args) or 0)
