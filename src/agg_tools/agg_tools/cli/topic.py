"""Topics on the graph: list, info (types, endpoints, QoS), hz (message rate)."""

from __future__ import annotations

import argparse
import math
import time

from agg_core.errors import ExitCode, TypeDefinitionError

HELP = "list topics, show their endpoints, measure their rate"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="topic_verb", metavar="list|info|hz", required=True)
    listing = sub.add_parser("list", help="topics on the graph")
    listing.add_argument("-t", "--show-types", action="store_true")
    listing.add_argument("--spin-time", type=float, default=1.5, metavar="S", help="discovery time (default 1.5 s)")
    info = sub.add_parser("info", help="type, publishers and subscriptions of a topic")
    info.add_argument("topic")
    info.add_argument("-v", "--verbose", action="store_true", help="each endpoint with its QoS")
    info.add_argument("--spin-time", type=float, default=5.0, metavar="S", help="max discovery time (default 5 s)")
    hz = sub.add_parser("hz", help="rate of a topic")
    hz.add_argument("topic")
    hz.add_argument("--window", type=int, default=100, metavar="N", help="messages in the rate window")
    hz.add_argument("--count", type=int, metavar="N", help="exit after N reports")
    hz.add_argument("--timeout", type=float, default=10.0, metavar="S")


def run(args: argparse.Namespace) -> int:
    from agg_tools.cli.api import CliNode

    with CliNode("agg_topic", own_signals=args.topic_verb == "hz") as cli:
        if args.topic_verb == "list":
            cli.spin_for(args.spin_time)
            for name, types in sorted(cli.node.get_topic_names_and_types()):
                print(f"{name} [{', '.join(types)}]" if args.show_types else name)
            return ExitCode.OK
        if args.topic_verb == "info":
            return _info(cli, args)
        return _hz(cli, args)


def _qos_text(profile) -> str:
    return (f"reliability={profile.reliability.name.lower()} durability={profile.durability.name.lower()} "
            f"history={profile.history.name.lower()} depth={profile.depth}")


def _info(cli, args) -> int:
    from agg_core.errors import TopicNotFoundError

    topic = cli.node.resolve_topic_name(args.topic)
    deadline = time.monotonic() + args.spin_time
    while True:  # discovery takes a moment; answer as soon as the topic is seen
        types = dict(cli.node.get_topic_names_and_types()).get(topic)
        if types or time.monotonic() >= deadline:
            break
        cli.spin_for(0.1)
    if not types:
        raise TopicNotFoundError(f"topic {topic} is not on the graph (waited {args.spin_time:g} s)")
    cli.spin_for(0.3)  # let the remaining endpoints of the topic arrive
    while True:
        publishers = cli.node.get_publishers_info_by_topic(topic)
        subscriptions = cli.node.get_subscriptions_info_by_topic(topic)
        # an endpoint can be discovered before its participant's node names are: wait for them
        unnamed = [e for e in (*publishers, *subscriptions) if "_UNKNOWN_" in e.node_name]
        if not unnamed or time.monotonic() >= deadline:
            break
        cli.spin_for(0.1)
    print(f"Type: {', '.join(types)}")
    print(f"Publisher count: {len(publishers)}")
    print(f"Subscription count: {len(subscriptions)}")
    if args.verbose:
        for kind, endpoints in (("Publisher", publishers), ("Subscription", subscriptions)):
            for endpoint in endpoints:
                print(f"  {kind}: {endpoint.node_namespace.rstrip('/')}/{endpoint.node_name} "
                      f"{_qos_text(endpoint.qos_profile)}")
    return ExitCode.OK


def _hz(cli, args) -> int:
    from rclpy.qos import qos_profile_sensor_data

    from agg_tools.cli.api import wait_for_topic_type
    from agg_tools.ros.types import try_message_class

    topic = cli.node.resolve_topic_name(args.topic)
    type_name = wait_for_topic_type(cli, topic, args.timeout)
    msg_type = try_message_class(type_name)
    if msg_type is None:
        raise TypeDefinitionError(f"type {type_name} of {topic} has no definition here")
    arrivals: list[float] = []

    def on_message(_data) -> None:
        arrivals.append(time.monotonic())
        del arrivals[:-(args.window + 1)]

    # raw: the rate does not need decoded messages; sensor QoS matches any publisher
    cli.node.create_subscription(msg_type, topic, on_message, qos_profile_sensor_data, raw=True)
    reports = 0
    next_report = time.monotonic() + 1.0
    while not cli.stop_requested and (args.count is None or reports < args.count):
        cli.executor.spin_once(timeout_sec=0.05)
        if time.monotonic() < next_report:
            continue
        next_report += 1.0
        if len(arrivals) < 2:
            print("no new messages", flush=True)
        else:
            gaps = [b - a for a, b in zip(arrivals, arrivals[1:])]
            mean = sum(gaps) / len(gaps)
            std = math.sqrt(sum((g - mean) ** 2 for g in gaps) / len(gaps))
            print(f"average rate: {1.0 / mean:.3f}\n\tmin: {min(gaps):.3f}s max: {max(gaps):.3f}s "
                  f"std dev: {std:.5f}s window: {len(gaps)}", flush=True)
        reports += 1
    return ExitCode.OK


