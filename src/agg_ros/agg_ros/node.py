"""Start-up and shutdown of rclpy processes (nodes and `agg` verbs), done once here."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

import rclpy
from agg_core.errors import AggError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from agg_ros.environment import apply_transport_defaults

__all__ = ["init_ros", "run_node"]


def init_ros(args: Sequence[str] | None = None, *, own_signals: bool = False) -> None:
    """rclpy.init with the shipped transport profile.

    own_signals: the caller installs its own SIGINT/SIGTERM handlers (CLI verbs that must
    finish writing on a signal); rclpy then installs none.
    """
    apply_transport_defaults()
    options = SignalHandlerOptions.NO if own_signals else SignalHandlerOptions.ALL
    rclpy.init(args=list(args) if args is not None else None, signal_handler_options=options)


def run_node(node_factory: Callable[[], Node], args: Sequence[str] | None = None, *,
             task: Callable[[Node], None] | None = None, own_signals: bool = False) -> int:
    """Jazzy's pattern: init, run in try, destroy and try_shutdown in finally.

    task: what to do with the node (default: rclpy.spin); nodes that must finish work on
    a signal (player, recorder) pass their own loop with own_signals=True. A node that
    cannot start or run because of its input or configuration (AggError, e.g. a bad
    parameter or a damaged bag) logs one line and exits with the error's code instead of
    a traceback."""
    init_ros(sys.argv if args is None else args, own_signals=own_signals)
    node = None
    code = 0
    try:
        node = node_factory()
        (task or rclpy.spin)(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except AggError as error:
        if node is not None:
            node.get_logger().error(str(error))
        else:
            print(f"{getattr(node_factory, '__name__', 'node')}: error: {error}", file=sys.stderr)
        code = error.exit_code
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
