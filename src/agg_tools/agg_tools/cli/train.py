"""`agg train WHAT ...`: training commands; each package contributes its models through the
`agg.train` entry point group (HELP, add_arguments, run), e.g.

    agg train seg2d --dataset data/images_train --out models/seg2d_maskrcnn.pt
"""

from __future__ import annotations

import argparse

from agg_tools.cli.plugins import add_plugin_subcommands

HELP = "train a model (resumable; uses a CUDA GPU when present)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_plugin_subcommands(parser, "agg.train", dest="train_what", run_key="train_run")


def run(args: argparse.Namespace) -> int:
    return int(args.train_run(args) or 0)
