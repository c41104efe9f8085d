"""Run a package's console entry point: python -m agg_tools.launch.entry PACKAGE EXECUTABLE [ARGS...]

Used by `agg launch` so that executables resolve per package (as `ros2 run` does) even
where two packages' console scripts would share a name in the venv's bin/.
"""

from __future__ import annotations

import sys
from importlib import metadata


def main() -> None:
    if len(sys.argv) < 3:
        print("usage: python -m agg_tools.launch.entry PACKAGE EXECUTABLE [ARGS...]", file=sys.stderr)
        sys.exit(2)
    package, executable = sys.argv[1], sys.argv[2]
    matches = [ep for ep in metadata.distribution(package).entry_points
               if ep.group == "console_scripts" and ep.name == executable]
    if not matches:
        print(f"package {package!r} has no executable {executable!r}", file=sys.stderr)
        sys.exit(2)
    sys.argv = [executable, *sys.argv[3:]]
    sys.exit(matches[0].load()())


if __name__ == "__main__":
    main()
