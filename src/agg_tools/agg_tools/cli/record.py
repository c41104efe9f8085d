"""Record topics into a rosbag2-compatible MCAP bag (metadata.yaml + one .mcap file).

Message definitions are embedded, so rosbags, the mcap tools and Foxglove open the bag.
SIGINT or SIGTERM stop the recording cleanly: pending messages are written and the bag
is closed. A recorder killed without warning leaves an MCAP file readable up to its last
complete chunk (agg bag info and agg play read such files).
"""

from __future__ import annotations

import argparse
import sys
import time

from agg_core.errors import ExitCode, TopicNotFoundError, UsageError

from agg_tools.bag import BagWriter

HELP = "record topics to a bag"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record")
    parser.add_argument("-o", "--output", required=True, help="bag folder to create")
    parser.add_argument("-a", "--all", action="store_true", help="record every topic (but /rosout, /parameter_events)")
    parser.add_argument("--exclude", metavar="REGEX", help="with --all: topics not to record")
    parser.add_argument("--include-system-topics", action="store_true", help="with --all: also /rosout, /parameter_events")
    parser.add_argument("--compression", choices=("none", "zstd", "lz4"), default="none",
                        help="MCAP chunk compression (default none)")
    parser.add_argument("-b", "--max-bag-size", type=int, default=0, metavar="BYTES",
                        help="split into a new file when one reaches BYTES (0: never; as ros2 bag record -b)")
    parser.add_argument("-d", "--max-bag-duration", type=float, default=0.0, metavar="S",
                        help="split into a new file when one spans S seconds (0: never; as ros2 bag record -d)")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    parser.add_argument("--max-messages", type=int, metavar="N", help="stop after N messages")
    parser.add_argument("--topic-timeout", type=float, metavar="S",
                        help="fail if a named topic has not appeared after S seconds")


def run(args: argparse.Namespace) -> int:
    from agg_tools.cli.api import CliNode
    from agg_tools.ros.recorder import BagRecorder, RecordOptions

    if bool(args.topics) == bool(args.all):
        raise UsageError("give topics to record or --all (not both)")
    options = RecordOptions(topics=tuple(args.topics), all_topics=args.all, exclude=args.exclude,
                            include_system_topics=args.include_system_topics)
    with CliNode("agg_recorder", own_signals=True) as cli:
        writer = BagWriter(args.output, compression=args.compression, max_file_bytes=args.max_bag_size,
                           max_file_s=args.max_bag_duration)
        recorder = BagRecorder(cli.node, writer, options, log=lambda text: print(f"[agg record] {text}", file=sys.stderr))
        started = time.monotonic()
        code = ExitCode.OK
        try:
            while not cli.stop_requested:
                cli.executor.spin_once(timeout_sec=0.05)
                elapsed = time.monotonic() - started
                if args.duration is not None and elapsed >= args.duration:
                    break
                if args.max_messages is not None and recorder.stats.messages >= args.max_messages:
                    break
                if args.topic_timeout is not None and elapsed >= args.topic_timeout and recorder.missing_topics():
                    raise TopicNotFoundError(f"topic(s) {', '.join(recorder.missing_topics())} did not appear "
                                             f"within {args.topic_timeout:g} s")
            recorder.stop_discovery()
            recorder.drain(cli.executor)
        finally:
            writer.close()
        stats = recorder.stats
        print(f"[agg record] wrote {stats.messages} messages ({stats.bytes / 1e6:.1f} MB) on "
              f"{len(stats.per_topic)} topics to {args.output} (first to last write {stats.write_span_s:.2f} s)",
              file=sys.stderr)
        return code
