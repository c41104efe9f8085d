"""`agg eval WHAT ...`: evaluation commands that print the figures the README reports.

Each package contributes its evaluations through the `agg.eval` entry point group, one
module per evaluation with HELP, add_arguments(parser) and run(args) -> int, e.g.

    agg eval three-view --dataset data/conveyor_test --fit-c1-on data/conveyor_cal
"""

from __future__ import annotations

import argparse
from importlib import metadata

VERB = "eval"
HELP = "evaluate a stage against ground truth and print its figures"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    evaluations = parser.add_subparsers(dest="eval_what", metavar="WHAT", required=True)
    for entry in sorted(metadata.entry_points(group="agg.eval"), key=lambda e: e.name):
        module = entry.load()
        sub = evaluations.add_parser(entry.name, help=module.HELP, description=module.__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(sub)
        sub.set_defaults(eval_run=module.run)


def run(args: argparse.Namespace) -> int:
    return int(args.eval_run(args) or 0)
