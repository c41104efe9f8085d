"""`agg export RESULTS_BAG --csv OUT.csv | --json OUT.json [--units si|us]`: one row per
measured rock of any graph's results (stockpile photos, conveyor, LiDAR or UAV stockpile),
with units in the header, the scale source, the gradation's filters and whether the rock
counts in the gradation (and why not). `agg report` writes the same table beside its page.

    agg export out/lidar_stockpile/results --csv out/rocks.csv --units us
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agg_core.errors import ExitCode, UsageError

HELP = "the per-rock table of a results bag as CSV or JSON"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=Path, help="a bag recorded from a graph")
    parser.add_argument("--csv", type=Path, help="write the rows as CSV (the header names each unit)")
    parser.add_argument("--json", type=Path, help="write the rows as JSON")
    parser.add_argument("--units", choices=("si", "us"), default="si",
                        help="si (m, kg, m^3; default) or us (inches, pounds, cubic feet)")


def write_rock_table(bag: Path, *, csv_path: Path | None, json_path: Path | None, units: str) -> list:
    from agg_core.rocks import rows_to_csv, rows_to_json

    from agg_tools.results import rocks_of_bag

    rows = rocks_of_bag(bag)
    if csv_path is not None:
        csv_path.parent.mkdir(parents=True, exist_ok=True)
        csv_path.write_text(rows_to_csv(rows, units))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(rows_to_json(rows, units, bag=str(bag)))
    return rows


def run(args: argparse.Namespace) -> int:
    if args.csv is None and args.json is None:
        raise UsageError("name an output: --csv OUT.csv and/or --json OUT.json")
    rows = write_rock_table(args.bag, csv_path=args.csv, json_path=args.json, units=args.units)
    by_source: dict[str, list[int]] = {}
    for row in rows:
        counts = by_source.setdefault(row.source, [0, 0])
        counts[0] += 1
        counts[1] += row.counted
    for source, (total, counted) in sorted(by_source.items()):
        print(f"{source}: {total} rocks, {counted} counted in the gradation")
    for path in (args.csv, args.json):
        if path is not None:
            print(f"wrote {path} ({args.units} units)")
    return ExitCode.OK
