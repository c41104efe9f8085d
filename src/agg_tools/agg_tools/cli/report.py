"""Gradation report of a results bag: per gradation topic and metric the latest report
(for the run-accumulated `gradation` topic, the whole run), plotted as histogram plus
percent-passing curve, with the latest overlay images, in OUT/index.html and PNGs.

    agg report out/stockpile_2d/results --out out/stockpile_2d/report
    agg report RESULTS --out DIR --truth bags/sim_stockpile_photos/ground_truth.json --inches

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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=Path, help="a bag recorded from the graph (with GradationReport topics)")
    parser.add_argument("--out", required=True, type=Path, help="folder for index.html and the PNGs")
    parser.add_argument("--topic", action="append", help="gradation topic(s) to report (default: every "
                        "GradationReport topic whose name ends in 'gradation' and not 'image_gradation')")
    parser.add_argument("--truth", type=Path, help="true sizes to draw beside the measured curves")
    parser.add_argument("--inches", action="store_true", help="lengths in inches (reports only; messages stay SI)")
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
    truth = _truth(args.truth)
    latest: dict[tuple[str, str], object] = {}
    for topic, _, message in decoded_messages(args.bag, args.topic, type_name=GRADATION_TYPE):
        if args.topic or (topic.endswith("gradation") and not topic.endswith("image_gradation")):
            latest[(topic, message.size_metric)] = message
    if not latest:
        raise UsageError(f"{args.bag}: no gradation reports (topics of type {GRADATION_TYPE}) to report")
    curves = []
    for (topic, metric), message in sorted(latest.items()):
        values, weights = truth.get(metric, (None, None))
        curves.append(Curve(metric, message.size_unit, message.weighting, np.asarray(message.bin_edges),
                            np.asarray(message.counts), np.asarray(message.percent_passing), message.sample_size,
                            message.rejected_count, list(message.filters_applied), sample_id=message.sample_id or topic,
                            truth=values, truth_weights=weights))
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
    page = write_report(args.out, args.title or f"Gradation report: {args.bag.name}", curves, pictures=pictures,
                        inches=args.inches, notes=notes)
    for curve in curves:
        print(f"{curve.sample_id} {curve.size_metric}: {curve.sample_size} particles ({curve.weighting}), "
              f"{curve.rejected} left out")
    print(f"wrote {page}")
    return 0
