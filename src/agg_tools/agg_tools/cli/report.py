"""Gradation report of a results bag: per gradation topic and metric the latest report
(for the run-accumulated `gradation` topic, the whole run), plotted as histogram plus
percent-passing curve, with the latest overlay images, in OUT/index.html and PNGs.

    agg report out/stockpile_2d/results --out out/stockpile_2d/report
    agg report RESULTS --out DIR --truth bags/sim_stockpile_photos/ground_truth.json --units us
    agg report out/lidar_stockpile/results --out DIR --spec FP14-1    # a verdict against a spec class

Beside index.html it writes rocks.csv and rocks.json (`agg export`'s per-rock table) when the
bag holds measured rocks. --spec NAME (a bundled class, see agg_core/data/specs) or FILE.yaml
(your own bands; FILE.yaml:CLASS for one class of it) adds, per rock source, the verdict with
a 95% bootstrap interval per control point and the best-matching class of that standard.

A bag with StockpileVolume topics (the pile_volume node of the LiDAR and UAV graphs) also gets
its last volume and tonnage on the page; a bag with only those gets a page of them.

--truth takes {"truth": {"<size_metric>": [values in SI], ...}} or a simulated bag's
ground_truth.json (the mass of every rock visible in its images).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agg_core.errors import UsageError

HELP = "write the gradation report (PNG + HTML) of a results bag"

GRADATION_TYPE = "agg_msgs/msg/GradationReport"
VOLUME_TYPE = "agg_msgs/msg/StockpileVolume"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=Path, help="a bag recorded from the graph (with GradationReport or "
                        "StockpileVolume topics)")
    parser.add_argument("--out", required=True, type=Path, help="folder for index.html and the PNGs")
    parser.add_argument("--topic", action="append", help="gradation topic(s) to report (default: every "
                        "GradationReport topic whose name ends in 'gradation' and not 'image_gradation')")
    parser.add_argument("--truth", type=Path, help="true sizes to draw beside the measured curves")
    parser.add_argument("--units", choices=("si", "us"), default=None,
                        help="si (mm, kg; default) or us (inches, pounds) in the page and the rock table; messages stay SI")
    parser.add_argument("--inches", action="store_true", help="the same as --units us")
    parser.add_argument("--spec", action="append", default=[], metavar="NAME_OR_FILE",
                        help="check the rocks against a specification class (repeat for several); an unknown name "
                             "lists the known ones")
    parser.add_argument("--title", default="", help="page title")
    parser.add_argument("--picture", type=Path, action="append", default=[],
                        help="a PNG to show on the page (repeat for several)")


def _truth(path: Path | None) -> dict:
    import numpy as np

    if path is None:
        return {}
    try:
        document = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise UsageError(f"--truth {path}: {error}") from None
    if "truth" in document:
        return {name: (np.asarray(values, float), None) for name, values in document["truth"].items()}
    if "instances" in document and "images" in document:
        visible = {i for image in document["images"] for i in image.get("visible_instances", [])}
        masses = np.array([r["mass_kg"] for r in document["instances"] if r["instance_id"] in visible], float)
        return {"mass_kg": (masses, masses)}
    raise UsageError(f"--truth {path}: expected {{'truth': {{metric: values}}}} or a simulated bag's ground_truth.json")


def run(args: argparse.Namespace) -> int:
    import numpy as np
    from agg_core.report import Curve, write_report
    from agg_ros.convert import image_to_rgb

    from agg_tools.ros.types import decoded_messages

    if not args.bag.exists():
        raise UsageError(f"{args.bag}: no such bag")
    if args.inches and args.units == "si":
        raise UsageError("--inches and --units si disagree: give one")
    units = "us" if args.inches else (args.units or "si")
    args.inches = units == "us"
    from agg_core.specs import find_spec

    specs = [find_spec(name) for name in args.spec]          # an unknown spec fails before any work
    truth = _truth(args.truth)
    latest: dict[tuple[str, str], object] = {}
    for topic, _, message in decoded_messages(args.bag, args.topic, type_name=GRADATION_TYPE):
        if args.topic or (topic.endswith("gradation") and not topic.endswith("image_gradation")):
            latest[(topic, message.size_metric)] = message
    volumes = _latest_volumes(args.bag)
    if not latest and not volumes:
        raise UsageError(f"{args.bag}: no gradation reports (topics of type {GRADATION_TYPE}) and no stockpile "
                         f"volumes ({VOLUME_TYPE}) to report")
    curves = []
    for (topic, metric), message in sorted(latest.items()):
        values, weights = truth.get(metric, (None, None))
        curves.append(Curve(metric, message.size_unit, message.weighting, np.asarray(message.bin_edges),
                            np.asarray(message.counts), np.asarray(message.percent_passing), message.sample_size,
                            message.rejected_count, list(message.filters_applied), sample_id=message.sample_id or topic,
                            truth=values, truth_weights=weights,
                            d_percents=tuple(getattr(message, "d_percents", ())),
                            d_values=tuple(getattr(message, "d_values", ()))))
    pictures = {}
    import cv2

    for topic, _, message in decoded_messages(args.bag, type_name="sensor_msgs/msg/Image"):
        if topic.endswith("overlay"):
            ok, png = cv2.imencode(".png", cv2.cvtColor(image_to_rgb(message), cv2.COLOR_RGB2BGR))
            if ok:
                pictures[f"{topic.strip('/').replace('/', '_')}.png"] = png.tobytes()
    for picture in args.picture:
        if not picture.is_file():
            raise UsageError(f"--picture {picture}: no such file")
        pictures[picture.name] = picture.read_bytes()
    notes = [f"bag {args.bag}", f"{len(curves)} gradation curve(s) from {', '.join(sorted({t for t, _ in latest}))}"]
    if args.truth:
        notes.append(f"ground truth {args.truth} ({', '.join(truth) or 'no matching metric'})")
    if specs and not latest:
        raise UsageError(f"{args.bag}: --spec needs measured rocks, and the bag has no gradation reports (topics of "
                         f"type {GRADATION_TYPE}); its stockpile volumes are reported without --spec")
    sections = (_rock_table_and_verdicts(args, units, specs, notes) if latest else []) + \
        _volume_section(volumes, units)
    page = write_report(args.out, args.title or f"Gradation report: {args.bag.name}", curves, pictures=pictures,
                        inches=args.inches, notes=notes, sections=sections)
    for curve in curves:
        print(f"{curve.sample_id} {curve.size_metric}: {curve.sample_size} particles ({curve.weighting}), "
              f"{curve.rejected} left out")
    for topic, volume in volumes.items():
        print(f"{topic}: {_volume_line(volume, units)}")
    print(f"wrote {page}")
    return 0


def _latest_volumes(bag: Path) -> dict:
    """The last StockpileVolume of each topic of the bag."""
    from agg_tools.ros.types import decoded_messages

    return {topic: message for topic, _, message in decoded_messages(bag, type_name=VOLUME_TYPE)}


def _volume_line(volume, units: str) -> str:
    from agg_core.volume import describe_volume

    if not volume.ok:
        return f"no volume: {volume.message}"
    return describe_volume(volume.volume_m3, volume.footprint_m2, volume.max_height_m, base=volume.base,
                           cell_m=volume.cell_m, bulk_density_kg_m3=volume.bulk_density_kg_m3, units=units)


def _volume_section(volumes: dict, units: str) -> list[str]:
    import html

    if not volumes:
        return []
    items = "".join(f"<li><b>{html.escape(v.sample_id or t)}</b> ({html.escape(t)}): {html.escape(_volume_line(v, units))}"
                    "</li>" for t, v in volumes.items())
    return [f"<h2>Stockpile volume</h2><p>The pile's bulk volume above its base (agg_core.volume, the "
            f"pile_volume node), from the last cloud of the run.</p><ul>{items}</ul>"]


def _rock_table_and_verdicts(args, units: str, specs, notes: list[str]) -> list[str]:
    """rocks.csv / rocks.json beside the page, and a section per spec and rock source."""
    from agg_core.errors import UsageError as _UsageError
    from agg_core.report import plot_spec, spec_html
    from agg_core.specs import MEASURES, evaluate_spec

    from agg_tools.cli.export import write_rock_table

    args.out.mkdir(parents=True, exist_ok=True)
    try:
        rows = write_rock_table(args.bag, csv_path=args.out / "rocks.csv", json_path=args.out / "rocks.json", units=units)
    except _UsageError as error:
        if specs:
            raise
        notes.append(f"no per-rock table: {error}")
        return []
    notes.append(f"per-rock table: rocks.csv, rocks.json ({len(rows)} rocks, {units} units)")
    sections = []
    sources = sorted({row.source for row in rows})
    for spec, family in specs:
        for source in sources:
            counted = [r for r in rows if r.source == source and r.counted]
            values = [getattr(r, MEASURES[spec.measure]) for r in counted]
            masses = [r.mass_kg for r in counted]
            verdict = evaluate_spec(spec, values, masses)
            ranked = sorted(family, key=lambda s: evaluate_spec(s, values, masses, resamples=1).distance())
            name = f"spec_{spec.name}_{source.strip('/').replace('/', '_')}.png"
            png = plot_spec(verdict, values, masses, args.out / name,
                            title=f"{source}: {spec.name} {verdict.status} ({verdict.sample_size} rocks)")
            sections.append(f"<h3>{source}</h3>" + spec_html(verdict, ranked[0].name if ranked else "-", png))
            print(f"{source} against {spec.name}: {verdict.status.upper()} ({verdict.sample_size} rocks; best-matching "
                  f"class {ranked[0].name if ranked else '-'})")
            for point in verdict.points:
                print(f"  D{point.point.percent:g}: {spec.to_unit(point.value_si):.3g} {spec.unit} "
                      f"(95% {spec.to_unit(point.low_ci_si):.3g}-{spec.to_unit(point.high_ci_si):.3g}), limits "
                      f"{spec.to_unit(point.point.low_si):.3g}-{spec.to_unit(point.point.high_si):.3g}: {point.status}")
    return sections
