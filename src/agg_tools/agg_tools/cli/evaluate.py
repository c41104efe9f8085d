"""`agg eval WHAT ...`: evaluation commands that print the figures docs/results.md reports.

Each package contributes its evaluations through the `agg.eval` entry point group, one
module per evaluation with HELP, add_arguments(parser) and run(args) -> int, e.g.

    agg eval three-view --dataset data/conveyor_test --fit-c1-on data/conveyor_cal
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agg_core.numeric_platform import dataset_origin_note

from agg_tools.cli.plugins import add_plugin_subcommands

VERB = "eval"
HELP = "evaluate a stage against ground truth and print its figures"


def add_dataset_arguments(parser: argparse.ArgumentParser, *, made_by: str, models: tuple[str, ...], unit: str,
                          dataset_required: bool = True) -> None:
    """The arguments every evaluation takes: its dataset, the model, a limit, JSON output."""
    parser.add_argument("--dataset", required=dataset_required, type=Path, help=f"folder written by `{made_by}`")
    parser.add_argument("--model", default=models[0], choices=models)
    parser.add_argument("--limit", type=int, help=f"first N {unit} only")
    parser.add_argument("--json", type=Path, help=f"write the per-{unit.rstrip('s')} results here")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_plugin_subcommands(parser, "agg.eval", dest="eval_what", run_key="eval_run")


def run(args: argparse.Namespace) -> int:
    if isinstance(getattr(args, "dataset", None), Path):
        note = dataset_origin_note(args.dataset)
        if note:
            print(f"agg eval: {note}", file=sys.stderr)
    return int(args.eval_run(args) or 0)
