"""Print messages of a topic as YAML-like text, as `ros2 topic echo` does.

Works for every type on the graph whose definition is here: installed types, agg_msgs,
and types generated from a bag's schemas by `agg play`. Long arrays are summarised.
"""

from __future__ import annotations

import argparse
import sys
import time

from agg_core.errors import ExitCode, UsageError

HELP = "print messages of a topic"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("topic")
    parser.add_argument("--once", action="store_true", help="print one message and exit")
    parser.add_argument("--count", type=int, metavar="N", help="print N messages and exit")
    parser.add_argument("--field", metavar="A.B", help="print only this field")
    parser.add_argument("--max-array", type=int, default=16, metavar="N",
                        help="summarise arrays longer than N (default 16)")
    parser.add_argument("--max-string", type=int, default=128, metavar="N",
                        help="cut strings longer than N characters (default 128)")
    parser.add_argument("--timeout", type=float, default=10.0, metavar="S",
                        help="fail if the topic has no publisher after S seconds (default 10)")
    parser.add_argument("--deadline", type=float, metavar="S",
                        help="with --count/--once: give up after S seconds (exit 9, saying how many arrived) when "
                             "the messages have not all come; a graph that ends on its echo then ends")
    parser.add_argument("--qos-reliability", choices=("auto", "reliable", "best_effort"), default="auto")


def run(args: argparse.Namespace) -> int:
    from agg_core.errors import TypeDefinitionError
    from agg_ros.qos import subscription_qos_for
    from rclpy.qos import ReliabilityPolicy

    from agg_tools.cli.api import CliNode, wait_for_topic_type
    from agg_tools.ros.format import format_message, select_field
    from agg_tools.ros.types import try_message_class

    limit = 1 if args.once else args.count
    if args.deadline is not None and (limit is None or not args.deadline > 0):
        raise UsageError("--deadline S: a positive number of seconds, with --count N or --once")
    started = time.monotonic()
    with CliNode("agg_echo", own_signals=True) as cli:
        topic = cli.node.resolve_topic_name(args.topic)
        type_name = wait_for_topic_type(cli, topic, args.timeout)
        msg_type = try_message_class(type_name)
        if msg_type is None:
            raise TypeDefinitionError(f"type {type_name} of {topic} has no definition here "
                                      "(not installed, and not generated from a bag)")
        offered = [info.qos_profile for info in cli.node.get_publishers_info_by_topic(topic)]
        qos = subscription_qos_for(offered, depth=100)
        if args.qos_reliability != "auto":
            qos.reliability = (ReliabilityPolicy.RELIABLE if args.qos_reliability == "reliable"
                               else ReliabilityPolicy.BEST_EFFORT)
        printed = {"n": 0}

        def on_message(message) -> None:
            if limit is not None and printed["n"] >= limit:
                return
            value = select_field(message, args.field) if args.field else message
            sys.stdout.write(format_message(value, max_array=args.max_array, max_string=args.max_string))
            sys.stdout.write("\n---\n")
            sys.stdout.flush()
            printed["n"] += 1

        cli.node.create_subscription(msg_type, topic, on_message, qos)
        while not cli.stop_requested and (limit is None or printed["n"] < limit):
            if args.deadline is not None and time.monotonic() - started > args.deadline:
                print(f"agg echo: {topic}: {printed['n']} of {limit} messages in {args.deadline:g} s; giving up",
                      file=sys.stderr)
                return ExitCode.NO_RESULT
            cli.executor.spin_once(timeout_sec=0.05)
    return ExitCode.OK
