"""One error root for the workspace, and the exit codes the `agg` CLI maps errors to.

User errors (a bad bag, a missing topic, a malformed graph file) print one line and exit
with a distinct code; only internal errors show a traceback.
"""

from __future__ import annotations

__all__ = [
    "AggError",
    "BagError",
    "ConversionError",
    "ExitCode",
    "GraphFileError",
    "InterfaceBuildError",
    "NodeDiedError",
    "TopicNotFoundError",
    "TypeDefinitionError",
    "UsageError",
]


class ExitCode:
    """Exit codes of `agg` verbs. 2 is argparse's own code for bad arguments."""

    OK = 0
    INTERNAL = 1
    USAGE = 2
    BAD_BAG = 3
    NO_TYPE_DEFINITION = 4
    TOPIC_NOT_FOUND = 5
    BAD_GRAPH_FILE = 6
    NODE_DIED = 7
    TIMEOUT = 8
    NO_RESULT = 9          # the input was read but gave no result (e.g. sides that do not register)
    INTERRUPTED = 130


class AggError(Exception):
    """Root of every error this project raises on purpose."""

    exit_code = ExitCode.INTERNAL


class UsageError(AggError):
    exit_code = ExitCode.USAGE


class BagError(AggError):
    """A bag that cannot be read: missing, truncated, corrupted, or not rosbag2/MCAP."""

    exit_code = ExitCode.BAD_BAG


class TypeDefinitionError(AggError):
    """A message type with no definition: not installed and not embedded in the bag."""

    exit_code = ExitCode.NO_TYPE_DEFINITION


class InterfaceBuildError(TypeDefinitionError):
    """A message definition that rosidl could not turn into a type support."""


class TopicNotFoundError(AggError):
    exit_code = ExitCode.TOPIC_NOT_FOUND


class GraphFileError(AggError):
    exit_code = ExitCode.BAD_GRAPH_FILE


class NodeDiedError(AggError):
    exit_code = ExitCode.NODE_DIED


class ConversionError(AggError, ValueError):
    """A message whose content does not describe a valid array (bad step, fields, size)."""
