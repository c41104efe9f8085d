"""Run a package's console entry point: python -m agg_tools.node_entry PACKAGE EXECUTABLE [ARGS...]

Used by `agg launch` so that executables resolve per package (as `ros2 run` does) even
where two packages' console scripts would share a name in the venv's bin/. Outside the
launch package, whose imports would come first: `agg launch` stopping a graph may interrupt
a node that is still importing, and it then ends quietly (exit 130) instead of printing a
KeyboardInterrupt traceback over the reason the graph stopped.
"""

import os
import signal
import sys


def _stopped_while_starting(signum, frame):
    # os._exit, not SystemExit: an exception raised while a C extension initialises (Open3D's
    # pybind11 module) comes out as "ImportError: initialization failed" with a traceback. The
    # node has taken in nothing yet, so there is nothing to finish or flush but the streams.
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(130)


signal.signal(signal.SIGINT, _stopped_while_starting)

from importlib import metadata  # noqa: E402  (after the handler: this import can be interrupted too)


def main() -> None:
    if len(sys.argv) < 3:
        print("usage: python -m agg_tools.node_entry PACKAGE EXECUTABLE [ARGS...]", file=sys.stderr)
        sys.exit(2)
    package, executable = sys.argv[1], sys.argv[2]
    matches = [ep for ep in metadata.distribution(package).entry_points
               if ep.group == "console_scripts" and ep.name == executable]
    if not matches:
        print(f"package {package!r} has no executable {executable!r}", file=sys.stderr)
        sys.exit(2)
    sys.argv = [executable, *sys.argv[3:]]
    entry = matches[0].load()
    signal.signal(signal.SIGINT, signal.default_int_handler)     # the node's own shutdown from here on
    try:
        code = entry()
    except KeyboardInterrupt:        # before the node's own try (rclpy.init): stopped while starting
        code = 130
    sys.exit(code)


if __name__ == "__main__":
    main()
