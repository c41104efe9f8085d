"""The synthetic aggregate world: datasets and bags, deterministic from --seed.

    agg sim library  --out data/library --rr3 40 --rr4 40 --rr5 5 [--ballast 20]
    agg sim piles    --out data/piles --count 10 [--mix RR3+RR4] [--form cone|layered]
    agg sim images   --out data/images --scenes 4
    agg sim conveyor --out data/conveyor --rocks 10
    agg sim pairs    --out data/pairs --shapes 20 [--orientations 16]
    agg sim orbits   --out data/orbits --count 3 [--images 40 --width 1600 --height 1200]
    agg sim orbits   --out data/uav_orbits --capture-seeds 1 2     # the bag's orbit, other piles
    agg sim turntable --out data/turntable --rocks 3 --seed 4
    agg sim bags     --out bags
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agg_core.errors import ExitCode, UsageError

HELP = "make the synthetic datasets and bags"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="sim_verb", metavar="library|piles|images|conveyor|pairs|orbits|turntable|bags", required=True)
    for name in ("library", "piles", "images", "conveyor", "pairs", "orbits", "turntable", "bags"):
        verb = sub.add_parser(name)
        verb.add_argument("--out", required=True, help="output folder")
        verb.add_argument("--seed", type=int, default=0)
        verb.add_argument("--quiet", action="store_true", help="no progress bar")
        if name == "library":
            for category, default in (("rr3", 40), ("rr4", 40), ("rr5", 5), ("ballast", 0)):
                verb.add_argument(f"--{category}", type=int, default=default, help=f"{category.upper()} rocks")
        elif name == "piles":
            verb.add_argument("--count", type=int, default=10)
            verb.add_argument("--mix", default="RR3", help="RR3, RR4 or RR3+RR4")
            verb.add_argument("--form", choices=("cone", "layered"), default="cone")
            verb.add_argument("--rocks", type=int, default=150, help="rocks per pile")
            verb.add_argument("--release", default="legacy",
                              help="where a cone's next rocks are dropped: legacy (0.8 spacings above the highest "
                              "released rock, which a one-rock wave ratchets up: mixed piles end still moving; every "
                              "dataset made before 2026-12-23 night) or clear (just clear of the rocks below)")
            verb.add_argument("--max-sim-s", type=float, default=8.0,
                              help="seconds of settling allowed after the last wave (the pile stops earlier at rest)")
        elif name == "images":
            verb.add_argument("--scenes", type=int, default=4)
            verb.add_argument("--style", choices=("pile", "belt"), default="pile",
                              help="pile: a pile seen from around it (ring, UAV, hand-held; the default); belt: a "
                              "densely packed rock field seen from above on a belt or soil, with fines, clumps, rock "
                              "colours beyond grey and a belt camera's exposure (core/belt_photos.py)")
            verb.add_argument("--views", type=int, default=8, help="belt: photos per scene")
            verb.add_argument("--width", type=int, help="default: pile 1024, belt 320")
            verb.add_argument("--height", type=int, help="default: pile 768, belt 320")
            verb.add_argument("--rocks", type=int, default=150, help="rocks per pile")
        elif name == "conveyor":
            verb.add_argument("--rocks", type=int, default=10)
            verb.add_argument("--category", default="RR3")
            verb.add_argument("--width", type=int, default=1024)
            verb.add_argument("--height", type=int, default=768)
        elif name == "orbits":
            verb.add_argument("--count", type=int, default=3, help="orbits (one pile each)")
            verb.add_argument("--images", type=int, default=24, help="photos per orbit (two heights)")
            verb.add_argument("--width", type=int, default=1024)
            verb.add_argument("--height", type=int, default=768)
            verb.add_argument("--mix", default="RR3", help="RR3, RR4 or RR3+RR4")
            verb.add_argument("--rocks", type=int, default=100, help="rocks per pile")
            verb.add_argument("--capture-seeds", type=int, nargs="+", metavar="SEED",
                              help="instead of --count: orbits of these capture seeds, as the bundled bag's "
                                   "(seed 0 is its pile)")
        elif name == "turntable":
            verb.add_argument("--rocks", type=int, default=3)
            verb.add_argument("--category", default="RR3")
            verb.add_argument("--views", type=int, default=20, help="photos per side")
            verb.add_argument("--width", type=int, default=1024)
            verb.add_argument("--height", type=int, default=768)
        elif name == "bags":
            verb.add_argument("--only", nargs="+", metavar="BAG", help=f"only these ({', '.join(BUNDLED)})")
        elif name == "pairs":
            verb.add_argument("--shapes", type=int, default=20)
            verb.add_argument("--orientations", type=int, default=16)
            verb.add_argument("--category", default="RR3")


def _progress(total: int, label: str, quiet: bool):
    from tqdm import tqdm

    bar = tqdm(total=total, desc=label, unit="item", disable=quiet, file=sys.stderr)
    return bar, bar.update


def run(args: argparse.Namespace) -> int:
    from agg_core.numeric_platform import numpy_simd_at_most_avx2

    from agg_capture.core import datasets
    from agg_capture.core.particles import format_library_summary

    if not numpy_simd_at_most_avx2():
        # `agg` caps numpy at AVX2 for this verb; here it could not (numpy imported first, or
        # NPY_*_CPU_FEATURES set by the user), so say that the copy is machine-specific.
        print("agg sim: note: numpy is not capped at AVX2 in this process, so these files match only "
              "machines that run the same numpy loops (dataset.json records them)", file=sys.stderr)

    out = Path(args.out)
    if args.sim_verb == "library":
        counts = {k: v for k, v in (("RR3", args.rr3), ("RR4", args.rr4), ("RR5", args.rr5), ("ballast", args.ballast)) if v}
        if not counts:
            raise UsageError("no rocks requested")
        bar, update = _progress(sum(counts.values()), "rocks", args.quiet)
        summary = datasets.write_library(out, counts, args.seed, update)
        bar.close()
        print(format_library_summary(summary))
    elif args.sim_verb == "piles":
        bar, update = _progress(args.count, "piles", args.quiet)
        datasets.write_piles(out, args.count, args.seed, mix=args.mix, form=args.form, rocks=args.rocks,
                             release=args.release, max_sim_s=args.max_sim_s, progress=update)
        bar.close()
    elif args.sim_verb == "images":
        bar, update = _progress(args.scenes, "scenes", args.quiet)
        if args.style == "belt":
            from agg_capture.core.belt_photos import write_belt_images

            write_belt_images(out, args.scenes, args.seed, views=args.views, width=args.width or 320,
                              height=args.height or 320, rocks=args.rocks, progress=update)
        else:
            datasets.write_images(out, args.scenes, args.seed, width=args.width or 1024, height=args.height or 768,
                                  rocks=args.rocks, progress=update)
        bar.close()
    elif args.sim_verb == "conveyor":
        bar, update = _progress(args.rocks, "rocks", args.quiet)
        datasets.write_conveyor(out, args.rocks, args.seed, category=args.category, width=args.width,
                                height=args.height, progress=update)
        bar.close()
    elif args.sim_verb == "pairs":
        bar, update = _progress(args.shapes, "shapes", args.quiet)
        datasets.write_pairs(out, args.shapes, args.seed, category=args.category, orientations=args.orientations,
                             progress=update)
        bar.close()
    elif args.sim_verb == "orbits":
        bar, update = _progress(len(args.capture_seeds) if args.capture_seeds else args.count, "orbits", args.quiet)
        datasets.write_orbits(out, args.count, args.seed, images=args.images, width=args.width, height=args.height,
                              mix=args.mix, rocks=args.rocks, capture_seeds=args.capture_seeds, progress=update)
        bar.close()
    elif args.sim_verb == "turntable":
        if args.rocks < 1 or args.views < 3:
            raise UsageError("--rocks must be at least 1 and --views at least 3")
        bar, update = _progress(args.rocks, "rocks", args.quiet)
        datasets.write_turntable(out, args.rocks, args.seed, category=args.category, views=args.views,
                                 width=args.width, height=args.height, progress=update)
        bar.close()
    else:
        write_bags(out, args.seed, args.quiet, only=args.only)
    print(f"wrote {out}")
    return ExitCode.OK


BUNDLED = {"sim_conveyor": "conveyor", "sim_stockpile_photos": "stockpile", "sim_uav_orbit": "uav",
           "sim_lidar_stockpile": "lidar"}


def write_bags(out: Path, seed: int, quiet: bool = False, only: list[str] | None = None) -> None:
    """The four bundled bags (or those named in `only`), each with ground_truth.json beside
    its metadata.yaml (and, where the truth is geometry, its meshes under truth/)."""
    import shutil

    from agg_core.jsonio import dump_json
    from agg_tools.bag import BagWriter, message_definition
    from agg_tools.bag.qos import RELIABLE_VOLATILE, STATIC_TRANSFORMS
    from rclpy.serialization import serialize_message

    from agg_capture.ros.sim_messages import rig_recording

    qos = [RELIABLE_VOLATILE]

    def absolute(topic: str) -> str:
        return topic if topic.startswith("/") else "/" + topic

    unknown = sorted(set(only or ()) - set(BUNDLED))
    if unknown:
        raise UsageError(f"unknown bag {', '.join(unknown)} (bundled: {', '.join(BUNDLED)})")
    chosen = {name: rig for name, rig in BUNDLED.items() if not only or name in only}
    bar, update = _progress(len(chosen), "bags", quiet)
    for name, rig in chosen.items():
        recording = rig_recording(rig, seed)
        path = out / name
        shutil.rmtree(path, ignore_errors=True)
        with BagWriter(path, compression="zstd") as writer:
            for topic, type_name in recording.topics.items():
                # /tf_static latched, as tf2's static broadcaster offers it
                offered = [STATIC_TRANSFORMS] if topic == "/tf_static" else qos
                writer.add_topic(absolute(topic), type_name, message_definition(type_name), offered)
            for topic, stamp, message in recording.messages:
                writer.write(absolute(topic), stamp, serialize_message(message))
        if recording.surfaces is not None:
            from agg_core.truth import write_stored_surfaces

            write_stored_surfaces(path, recording.truth, *recording.surfaces)
        dump_json(path / "ground_truth.json", recording.truth)
        update(1)
    bar.close()

