"""Play a rosbag2 bag (MCAP: one file, a folder, or a split bag) onto the graph.

Messages are published with each topic's recorded QoS. The player waits for subscribers
to match (--wait-for-subscribers), throttles itself to what reliable subscribers
acknowledge, and lingers at the end until they have everything. Types that are not
installed are generated from the schemas embedded in the bag.
"""

from __future__ import annotations

import argparse
import sys

from agg_core.errors import ExitCode, UsageError

from agg_tools.bag import BagReader

HELP = "play a bag"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="bag folder or .mcap file")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1.0)")
    parser.add_argument("--loop", action="store_true", help="play again from the start until interrupted")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these bag topics")
    parser.add_argument("--start", type=float, default=0.0, metavar="S", help="skip the first S seconds")
    parser.add_argument("--duration", type=float, default=None, metavar="D", help="play only D seconds")
    parser.add_argument("--remap", nargs="+", default=[], metavar="FROM:=TO", help="publish a bag topic under another name")
    parser.add_argument("--wait-for-subscribers", type=float, default=10.0, metavar="S",
                        help="wait at most S seconds for every topic to have a subscriber (default 10)")
    parser.add_argument("--subscribers", type=int, default=1, metavar="N",
                        help="matched subscribers each topic waits for (default 1)")
    parser.add_argument("--wait-for", nargs="+", default=[], metavar="TOPIC[:N]",
                        help="also wait (within --wait-for-subscribers) until each of these graph topics has N "
                             "subscribers (default 1): the downstream nodes and a recorder of their outputs up")
    parser.add_argument("--delay", type=float, default=0.0, metavar="S",
                        help="then wait S seconds before the first message (a recorder of downstream outputs "
                             "discovers them)")
    parser.add_argument("--linger", type=float, default=30.0, metavar="S",
                        help="wait at most S seconds for reliable subscribers to acknowledge (default 30)")
    parser.add_argument("--clock", type=float, nargs="?", const=40.0, default=0.0, metavar="HZ",
                        help="publish the bag's time on /clock (default 40 Hz, as ros2 bag play --clock) for nodes "
                             "run with use_sim_time")
    parser.add_argument("--quiet", action="store_true", help="no summary line")


def _remaps(items: list[str]) -> dict[str, str]:
    remap = {}
    for item in items:
        if ":=" not in item:
            raise UsageError(f"--remap takes FROM:=TO, got {item!r}")
        source, target = item.split(":=", 1)
        remap[source] = target
    return remap


def run(args: argparse.Namespace) -> int:
    from agg_tools.cli.api import CliNode
    from agg_tools.ros.player import BagPlayer, PlayOptions, parse_topic_subscribers

    options = PlayOptions(rate=args.rate, loop=args.loop, topics=tuple(args.topics) if args.topics else None,
                          start_offset_s=args.start, duration_s=args.duration,
                          wait_for_subscribers_s=args.wait_for_subscribers, min_subscribers=args.subscribers,
                          linger_s=args.linger, delay_s=args.delay, wait_for_topics=parse_topic_subscribers(args.wait_for),
                          remap=_remaps(args.remap), clock_hz=args.clock)
    reader = BagReader(args.bag)
    with CliNode("agg_player", own_signals=True) as cli:
        player = BagPlayer(cli.node, reader, options, log=lambda text: print(f"[agg play] {text}", file=sys.stderr))
        cli.on_stop(player.request_stop)
        # A damaged bag raises BagError after every readable message was played and
        # acknowledged (play() lingers in its finally).
        stats = player.play()
        if not args.quiet:
            mb = stats.bytes / 1e6
            print(f"[agg play] published {stats.messages} messages ({mb:.1f} MB) on {len(stats.per_topic)} "
                  f"topics in {stats.wall_s:.2f} s", file=sys.stderr)
        if stats.unacknowledged_topics:
            print(f"[agg play] warning: not acknowledged by every subscriber within {args.linger:g} s: "
                  f"{', '.join(stats.unacknowledged_topics)}", file=sys.stderr)
        if player.stop_requested:
            if stats.resume_offset_s is not None and not args.loop:
                print(f"[agg play] interrupted; resume with --start {stats.resume_offset_s:.9f}", file=sys.stderr)
            return ExitCode.INTERRUPTED
    return ExitCode.OK
