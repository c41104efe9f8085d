"""`agg diagnostics`: each node's message accounting (received, answered, diagnosed, dropped,
summed over its lives, and how many lives: restarts under `agg launch` count on) and its
latest problems, from /diagnostics.

    agg diagnostics                   # listen 3 s, print a table
    agg diagnostics --duration 10 --problems 5 --node /conveyor/three_view
"""

from __future__ import annotations

import argparse
import time

from agg_core.errors import ExitCode

HELP = "show each node's counters and latest problems from /diagnostics"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=3.0, metavar="S", help="listen this long (default 3 s)")
    parser.add_argument("--node", help="only this node (fully qualified, e.g. /conveyor/three_view)")
    parser.add_argument("--problems", type=int, default=3, metavar="N", help="latest problems per node (default 3)")


def run(args: argparse.Namespace) -> int:
    from agg_ros.diagnostics import _DIAGNOSTICS_QOS, COUNTERS, DIAGNOSTICS_TOPIC
    from diagnostic_msgs.msg import DiagnosticArray

    from agg_tools.cli.api import CliNode

    columns = (*COUNTERS, "lives")

    counters: dict[str, dict[str, str]] = {}
    problems: dict[str, list[str]] = {}
    levels = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}

    def on_array(array) -> None:
        for status in array.status:
            node, _, what = status.name.rpartition(": ")
            node = node or status.hardware_id
            if args.node and node != args.node:
                continue
            if what == "counters":
                counters[node] = {kv.key: kv.value for kv in status.values}
            else:
                level = levels.get(int.from_bytes(status.level, "little") if isinstance(status.level, bytes)
                                   else int(status.level), "?")
                problems.setdefault(node, []).append(f"{level} {what}: {status.message}")

    with CliNode("agg_diagnostics") as cli:
        cli.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, on_array, _DIAGNOSTICS_QOS)
        deadline = time.monotonic() + args.duration
        while time.monotonic() < deadline:
            cli.spin_for(0.1)
    nodes = sorted(set(counters) | set(problems))
    if not nodes:
        print(f"no diagnostics on {DIAGNOSTICS_TOPIC} within {args.duration:g} s")
        return ExitCode.OK
    width = max(len(n) for n in nodes)
    print(f"{'node':{width}}  " + "  ".join(f"{c:>9}" for c in columns))
    for node in nodes:
        values = counters.get(node, {})
        print(f"{node:{width}}  " + "  ".join(f"{values.get(c, '-'):>9}" for c in columns))
        for line in problems.get(node, [])[-args.problems:] if args.problems > 0 else []:
            print(f"{'':{width}}    {line}")
    return ExitCode.OK
