"""Start the nodes of a graph file as processes; stop them all on SIGINT/SIGTERM.

Each node's output is prefixed with its name. The launcher exits non-zero (7) when a node
dies and its restart policy does not bring it back, and 0 when the graph ends normally
(every node finished, or a node with on_exit: shutdown finished). See
agg_tools/launch/graph.py for the file format.
"""

from __future__ import annotations

import argparse
import signal
import sys

from agg_core.errors import ExitCode

HELP = "start the nodes of a graph file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("graph", help="graph YAML file")
    parser.add_argument("--grace", type=float, default=10.0, metavar="S",
                        help="seconds between SIGINT and SIGTERM at shutdown (default 10)")
    parser.add_argument("--check", action="store_true", help="validate the graph file and exit")
    parser.add_argument("--ros2-launch", action="store_true",
                        help="print the graph as a ROS 2 launch file (launch_yaml) for `ros2 launch`, and exit")
    parser.add_argument("--set", action="append", default=None, metavar="NODE.PARAMETER=VALUE", dest="overrides",
                        help="set a node's parameter over the graph file (repeat for several; the value as YAML), "
                        "e.g. --set photo_player.bag=bags/my_photos")


def run(args: argparse.Namespace) -> int:
    from agg_tools.launch import Supervisor, load_graph
    from agg_tools.launch.graph import override_parameters

    if args.ros2_launch:
        from agg_tools.launch.ros2 import ros2_launch_text

        print(ros2_launch_text(args.graph), end="")
        return ExitCode.OK
    graph = override_parameters(load_graph(args.graph), args.overrides or [])
    if args.check:
        for spec in graph.nodes:
            print(f"{spec.name}: {' '.join(spec.command)}")
            for name, value in (spec.parameters.items() if args.overrides else ()):
                print(f"    {name}: {value!r}")
        return ExitCode.OK
    supervisor = Supervisor(graph, grace_s=args.grace)
    interrupted = {"signal": None}

    def on_signal(signum, _frame):
        interrupted["signal"] = signum
        supervisor.request_stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    code = supervisor.run()
    if supervisor.failures:
        print(f"agg launch: error: node died: {', '.join(supervisor.failures)}", file=sys.stderr)
    return code
