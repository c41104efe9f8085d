"""Sub-commands that other packages contribute through an entry-point group (as ros2cli's
extension points): each entry is a module with HELP, add_arguments(parser) and run(args)."""

from __future__ import annotations

import argparse
from importlib import metadata

__all__ = ["add_plugin_subcommands"]


def add_plugin_subcommands(parser: argparse.ArgumentParser, group: str, *, dest: str, run_key: str) -> None:
    """`parser WHAT ...` for every module registered in `group`; the chosen module's run
    goes to args.<run_key>."""
    commands = parser.add_subparsers(dest=dest, metavar="WHAT", required=True)
    for entry in sorted(metadata.entry_points(group=group), key=lambda e: e.name):
        module = entry.load()
        sub = commands.add_parser(entry.name, help=module.HELP, description=module.__doc__,
                                  formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(sub)
        sub.set_defaults(**{run_key: module.run})
