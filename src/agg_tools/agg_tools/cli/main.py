"""`agg VERB ...`: one module per verb, each with add_arguments(parser) and run(args) -> int.

User errors (AggError) print one line `agg VERB: error: ...` and exit with the error's
code (agg_core.errors.ExitCode); only unexpected errors print a traceback, and a crash
inside a native library (SIGSEGV and the like) prints the Python stack that reached it.
"""

from __future__ import annotations

import argparse
import faulthandler
import sys

from agg_core.errors import AggError, ExitCode
from agg_core.numeric_platform import pin_portable_simd

VERBS = ("play", "record", "echo", "topic", "bag", "launch", "diagnostics", "eval", "train", "report", "export",
         "volume", "docs")

#: Commands whose output must be the same bytes on every machine for a seed: the generators
#: (`agg sim`), which write the data and its truth once. numpy's loops are capped at AVX2 for
#: them before anything imports numpy (agg_core.numeric_platform says why). The evaluations
#: read that stored truth and never simulate; they run capped too so that a figure they print
#: is comparable with the results page's across AVX2 and AVX-512 machines.
PORTABLE_SIMD_COMMANDS = (("sim",), ("eval", "recon"), ("eval", "stockpile"), ("eval", "completion"),
                          ("eval", "particles"))


def needs_portable_simd(words: list[str]) -> bool:
    """Whether the command line `words` (after `agg`) is one of PORTABLE_SIMD_COMMANDS."""
    return any(tuple(words[: len(command)]) == command for command in PORTABLE_SIMD_COMMANDS)


def _plugin_verbs() -> list:
    """Verbs other packages contribute through the `agg.verbs` entry point group (as
    ros2cli's extension points), e.g. agg_capture's `sim`: agg_tools never imports them."""
    from importlib import metadata

    return [entry.load() for entry in sorted(metadata.entry_points(group="agg.verbs"), key=lambda e: e.name)]


def build_parser() -> argparse.ArgumentParser:
    from agg_tools.cli import (
        bag,
        diagnostics,
        docs,
        echo,
        evaluate,
        export,
        launch,
        play,
        record,
        report,
        topic,
        train,
        volume,
    )

    parser = argparse.ArgumentParser(prog="agg", description="Aggregate imaging graph: bags, topics, launch.")
    verbs = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    for module in (play, record, echo, topic, bag, launch, diagnostics, evaluate, train, report, export, volume, docs,
                   *_plugin_verbs()):
        name = getattr(module, "VERB", module.__name__.rsplit(".", 1)[1])
        sub = verbs.add_parser(name, help=module.HELP, description=module.__doc__,
                               formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(sub)
        sub.set_defaults(run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    faulthandler.enable()
    words = sys.argv[1:] if argv is None else argv
    if needs_portable_simd(words):
        pin_portable_simd()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except AggError as error:
        print(f"agg {args.verb}: error: {error}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:
        return ExitCode.INTERRUPTED
    except BrokenPipeError:
        return ExitCode.OK


if __name__ == "__main__":
    sys.exit(main())
