"""Bags on disk: `agg bag info BAG` prints what `ros2 bag info` prints."""

from __future__ import annotations

import argparse
import datetime

from agg_core.bag import BagReader
from agg_core.errors import ExitCode

HELP = "describe a bag"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_verb", metavar="info", required=True)
    info = sub.add_parser("info", help="files, duration, topics, counts")
    info.add_argument("bag")


def _size(num_bytes: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if num_bytes < 1024 or unit == "GiB":
            return f"{num_bytes:.1f} {unit}" if unit != "B" else f"{num_bytes} B"
        num_bytes /= 1024
    return f"{num_bytes}"


def _time(ns: int) -> str:
    moment = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.UTC)
    return f"{moment.strftime('%b %d %Y %H:%M:%S.%f')[:-3]} UTC ({ns // 1_000_000_000}.{ns % 1_000_000_000:09d})"


def run(args: argparse.Namespace) -> int:
    reader = BagReader(args.bag)
    start, end = reader.time_bounds_ns()
    width = 19
    print(f"{'Files:':<{width}}{reader.files[0].name}")
    for path in reader.files[1:]:
        print(f"{'':<{width}}{path.name}")
    print(f"{'Bag size:':<{width}}{_size(sum(p.stat().st_size for p in reader.files))}")
    print(f"{'Storage id:':<{width}}mcap")
    print(f"{'Duration:':<{width}}{(end - start) / 1e9:.9f}s")
    print(f"{'Start:':<{width}}{_time(start)}")
    print(f"{'End:':<{width}}{_time(end)}")
    print(f"{'Messages:':<{width}}{reader.message_count}")
    topics = sorted(reader.topics.values(), key=lambda t: t.name)
    for index, topic in enumerate(topics):
        label = "Topic information:" if index == 0 else ""
        print(f"{label:<{width}}Topic: {topic.name} | Type: {topic.type} | Count: {topic.message_count} | "
              f"Serialization Format: {topic.serialization_format}")
    if not topics:
        print(f"{'Topic information:':<{width}}(none)")
    for path, reason in reader.damaged_files.items():
        print(f"{'Damaged:':<{width}}{path.name}: {reason}")
    return ExitCode.OK
