"""Three-view volume on a conveyor dataset: per-rock error table, MAPE of single runs and of
the average of the re-orientations (volume and mass), hand-measurement MAPE, segmentation
IoU per light.

    agg sim conveyor --out data/conveyor_cal --rocks 15 --seed 1
    agg sim conveyor --out data/conveyor_test --rocks 30 --seed 100
    agg eval three-view --dataset data/conveyor_test --fit-c1-on data/conveyor_cal

With --fit-c1-on, the seed's empirical systematic factor c1 is fitted on that calibration
set (rocks of known volume, never the test set) and the test figures are printed both with
the seed's c1 = 0.954 and with the fitted one.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agg_core.errors import UsageError
from agg_core.jsonio import dump_json

HELP = "three-view rock volume against the truth of a conveyor dataset"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dataset", required=True, type=Path, help="folder written by `agg sim conveyor`")
    parser.add_argument("--fit-c1-on", type=Path, help="calibration dataset to fit c1 on (not the test set)")
    parser.add_argument("--c1", type=float, default=None, help="systematic correction to evaluate (default: the seed's 0.954)")
    parser.add_argument("--specific-gravity", type=float, default=2.65)
    parser.add_argument("--limit", type=int, help="first N rocks only")
    parser.add_argument("--json", type=Path, help="write the full results here")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _print_table(summary: dict, out) -> None:
    print(f"{'rock':10} {'V true cm3':>10} {'run errors %':>24} {'avg %':>7} {'mass %':>7} {'hand %':>7}  light", file=out)
    for row in summary["table"]:
        runs = " ".join("  diag" if e is None else f"{e:+6.1f}" for e in row["run_errors_pct"])
        average = row.get("average_error_pct")
        mass = row.get("average_mass_error_pct")
        hand = row.get("hand_error_pct")
        fmt = lambda v: "      -" if v is None else f"{v:+7.1f}"  # noqa: E731
        print(f"{row['rock']:10} {row['true_volume_m3'] * 1e6:10.1f} {runs:>24} {fmt(average)} {fmt(mass)} {fmt(hand)}  "
              f"{','.join(row['light'])}", file=out)
        for reason in row["diagnosed"]:
            print(f"{'':10} diagnosed: {reason}", file=out)


def _print_summary(label: str, summary: dict, out) -> None:
    print(f"{label} (c1 = {summary['systematic_correction']:.4f}): volume MAPE single {summary['mape_single_pct']:.2f}%, "
          f"averaged {summary['mape_averaged_pct']:.2f}%; mass MAPE single {summary['mass_mape_single_pct']:.2f}%, "
          f"averaged {summary['mass_mape_averaged_pct']:.2f}%", file=out)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from agg_recon3d.core.three_view import SYSTEMATIC_CORRECTION, ThreeViewConfig
    from tqdm import tqdm

    from agg_eval.three_view import evaluate_dataset, fit_systematic_correction, summarise

    for folder in (args.dataset, args.fit_c1_on):
        if folder is not None and not (folder / "conveyor.json").is_file():
            raise UsageError(f"{folder}: not a conveyor dataset (no conveyor.json; make one with `agg sim conveyor`)")
    if args.fit_c1_on is not None and args.fit_c1_on.resolve() == args.dataset.resolve():
        raise UsageError("--fit-c1-on must be a calibration set other than the test --dataset")
    config = replace(ThreeViewConfig(), specific_gravity=args.specific_gravity)
    out = sys.stdout
    fitted = None
    if args.fit_c1_on is not None:
        with tqdm(desc="calibration rocks", unit="rock", disable=args.quiet, file=sys.stderr) as bar:
            calibration = evaluate_dataset(args.fit_c1_on, config, progress=bar.update)
        fitted = fit_systematic_correction(calibration)
        print(f"c1 fitted on {args.fit_c1_on} ({len(calibration.runs)} runs): {fitted:.4f} "
              f"(seed: {SYSTEMATIC_CORRECTION})", file=out)
    with tqdm(desc="test rocks", unit="rock", disable=args.quiet, file=sys.stderr) as bar:
        evaluation = evaluate_dataset(args.dataset, config, limit=args.limit, progress=bar.update)
    primary = args.c1 if args.c1 is not None else (fitted if fitted is not None else SYSTEMATIC_CORRECTION)
    summary = summarise(evaluation, primary)
    _print_table(summary, out)
    print(f"rocks {summary['rocks']}, runs {summary['runs']}, diagnosed {summary['diagnosed_runs']}; "
          f"{summary['seconds_per_triplet']:.3f} s per triplet (segmentation + reconstruction)", file=out)
    results = {"primary": summary}
    if fitted is not None and args.c1 is None:
        seed = summarise(evaluation, SYSTEMATIC_CORRECTION)
        _print_summary("seed c1", seed, out)
        results["seed_c1"] = seed
        results["fitted_c1"] = fitted
    _print_summary("reported" if fitted is None else "fitted c1", summary, out)
    print(f"hand measurement (cuboid of midway dimensions) MAPE {summary['hand_mape_pct']:.2f}%; "
          f"raw (uncorrected) single-run MAPE {summary['raw_mape_single_pct']:.2f}%", file=out)
    for key, stats in summary["iou"].items():
        print(f"segmentation IoU {key}: mean {stats['mean']:.4f}, min {stats['min']:.4f} over {stats['views']} views", file=out)
    if args.json:
        dump_json(args.json, results)
    return 0
