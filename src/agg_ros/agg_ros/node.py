"""Start-up and shutdown of rclpy processes (nodes and `agg` verbs), done once here."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Sequence

import rclpy
from agg_core.errors import AggError
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from agg_ros.environment import apply_transport_defaults

__all__ = ["GuardedNode", "init_ros", "run_node"]


class GuardedNode(Node):
    """A Node whose subscription, timer and service callbacks cannot end the process.

    rclpy lets an exception raised in a callback out of spin(), which ends the node and with
    it everything it had accepted. Here each callback is wrapped: an exception is diagnosed
    on /diagnostics (as an ERROR naming the topic, timer or service and the exception), the
    input the callback had counted as received is counted as diagnosed, a service answers
    its default response (success false where it has one) and the node serves the next
    message. Nodes create `self.diagnostics` (agg_ros.diagnostics.NodeDiagnostics) first.
    """

    def _guarded(self, callback, what: str, *, response_type=None):
        @functools.wraps(callback)     # rclpy reads the signature (message, or message and info)
        def guarded(*args):
            diagnostics = getattr(self, "diagnostics", None)
            received = diagnostics.counter("received") if diagnostics is not None else 0
            try:
                return callback(*args)
            except Exception as error:  # noqa: BLE001 - the node must outlive one bad callback
                reason = f"callback failed: {error!r}"
                if diagnostics is not None:
                    # the input this call had counted as received gets its one diagnostic
                    unanswered = diagnostics.counter("received") - received
                    diagnostics.diagnose(what, reason, level=DiagnosticStatus.ERROR, inputs=max(unanswered, 0))
                else:
                    self.get_logger().error(f"{what}: {reason}")
                if response_type is None:
                    return None
                response = response_type()
                if hasattr(response, "success"):
                    response.success = False
                if hasattr(response, "message"):
                    response.message = reason
                return response
        return guarded

    def create_sensor_subscription(self, msg_type, topic: str, callback, *, mode: str, depth: int = 10):
        """A subscription to a sensor stream that matches the drivers it meets
        (agg_ros.qos.SensorSubscription; `mode` is the node's sensor_qos parameter)."""
        from agg_ros.qos import SensorSubscription

        subscription = SensorSubscription(self, msg_type, topic, callback, mode=mode, diagnostics=self.diagnostics,
                                          depth=depth)
        self.sensor_subscriptions = [*getattr(self, "sensor_subscriptions", []), subscription]
        return subscription

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        return super().create_subscription(msg_type, topic, self._guarded(callback, topic), qos_profile, **kwargs)

    def create_timer(self, timer_period_sec, callback, *args, **kwargs):
        """Timers run on the steady clock unless given another: every timer of these nodes is
        housekeeping (idle and expiry checks, QoS checks, retries, diagnostics) that must go on
        when a node runs with use_sim_time and the /clock stops (a bag's end), or before it starts."""
        name = getattr(callback, "__name__", "timer")
        if not args:
            kwargs.setdefault("clock", Clock(clock_type=ClockType.STEADY_TIME))
        return super().create_timer(timer_period_sec, self._guarded(callback, f"timer {name}"), *args, **kwargs)

    def create_service(self, srv_type, srv_name, callback, **kwargs):
        return super().create_service(srv_type, srv_name,
                                      self._guarded(callback, f"service {srv_name}", response_type=srv_type.Response),
                                      **kwargs)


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
        try:
            node = node_factory()
        except Exception:
            if rclpy.ok():
                raise
            # A signal shut the context down while the node was being built (rclpy's handler
            # is in from init on), so creating its entities failed: it was stopped, not broken.
            return 0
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
        _shutdown_unless_a_signal_did()
    return code


def _shutdown_unless_a_signal_did() -> None:
    """rclpy.try_shutdown, where a signal may shut the context down at the same moment: rclpy's
    signal thread calls rcl_shutdown without the context's lock, between try_shutdown's ok()
    and its shutdown(), which then raises "rcl_shutdown already called" (CI, a loaded machine)."""
    try:
        rclpy.try_shutdown()
    except Exception:
        if rclpy.ok():
            raise
