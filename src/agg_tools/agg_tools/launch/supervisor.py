"""Run the nodes of a graph as child processes and supervise them.

Each node runs in its own process group and gets SIGTERM should the launcher die
(PR_SET_PDEATHSIG), so no node outlives `agg launch`. On SIGINT/SIGTERM every group gets
SIGINT, then SIGTERM after `grace_s`, then SIGKILL. A node that dies (non-zero exit or
killed by a signal the launcher did not send) is restarted if its policy allows;
otherwise the graph stops and the launcher exits with ExitCode.NODE_DIED.

Restarts lose no accounting: every ROS node gets a state folder (AGG_NODE_STATE_DIR) where
agg_ros.diagnostics keeps its counters, so a restarted node counts on from its previous
life and diagnoses what that life had received but not answered; at the end the launcher
prints, for each node that restarted, its lives, the time it was down (inputs published
then never reached it) and its counters summed over its lives.

The same counters tell when a graph has finished its work: when a node with `on_exit:
shutdown` ends (a player at the end of its bag), the others are given up to its
`shutdown_delay_s` to answer every input they received (received = answered + diagnosed +
dropped, none moving for SETTLE_S), then RECORDER_TAIL_S for the recorders to write the last
answers; the graph stops as soon as that holds, not after a fixed time that a slow machine
overruns.
"""

from __future__ import annotations

import ctypes
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import yaml
from agg_core.errors import ExitCode
from agg_ros.diagnostics import STATE_DIR_ENV, state_file_for
from agg_ros.environment import apply_transport_defaults

from agg_tools.launch.graph import Graph, NodeSpec

__all__ = ["Supervisor"]

_PR_SET_PDEATHSIG = 1
#: the graph's counters standing still this long, every input answered: its work is done
SETTLE_S = 1.0
#: then this long for the recorders to receive and write the last answers
RECORDER_TAIL_S = 1.0


def _die_with_parent() -> None:
    # Runs in the child between fork and exec.
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


@dataclass
class _Running:
    spec: NodeSpec
    process: subprocess.Popen
    reader: threading.Thread
    restarts: int = 0
    stopping: bool = False
    down_s: float = 0.0              # summed over its earlier lives: from death to the restart


def ros_arguments(spec: NodeSpec, params_dir: Path) -> list[str]:
    """The --ros-args part of a ROS node's command line."""
    args = ["--ros-args", "-r", f"__node:={spec.name}"]
    if spec.namespace:
        args += ["-r", f"__ns:={spec.namespace if spec.namespace.startswith('/') else '/' + spec.namespace}"]
    for path in spec.parameter_files:
        args += ["--params-file", str(path)]
    if spec.parameters:
        path = params_dir / f"{spec.name}.yaml"
        path.write_text(yaml.safe_dump({"/**": {"ros__parameters": spec.parameters}}, sort_keys=False))
        args += ["--params-file", str(path)]
    for source, target in spec.remappings.items():
        args += ["-r", f"{source}:={target}"]
    return args


class Supervisor:
    def __init__(self, graph: Graph, *, grace_s: float = 10.0,
                 output: Callable[[str], None] | None = None):
        self.graph = graph
        self.grace_s = grace_s
        self._print_lock = threading.Lock()
        self._output = output or (lambda line: (sys.stdout.write(line + "\n"), sys.stdout.flush()))
        self._running: dict[str, _Running] = {}
        # A plain flag, not a threading.Event: request_stop runs in a signal handler, and
        # Event.set() there deadlocks when the signal lands while the main thread holds the
        # Event's lock inside Event.wait() (seen as a launcher that never exits on SIGINT).
        self._stop_requested = False
        self._params_dir = Path(tempfile.mkdtemp(prefix="agg-launch-"))
        self._state_dir = self._params_dir / "state"
        self._state_dir.mkdir()
        self._restarted: dict[str, _Running] = {}
        self.exit_code = ExitCode.OK
        self.failures: list[str] = []

    def say(self, line: str) -> None:
        with self._print_lock:
            self._output(line)

    def request_stop(self, *_signal_args) -> None:
        """Safe to call from a signal handler: it only sets a flag."""
        self._stop_requested = True

    def _sleep_unless_stopped(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while not self._stop_requested:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            time.sleep(min(remaining, 0.05))

    # -- processes ----------------------------------------------------------------------------
    def _start(self, spec: NodeSpec, restarts: int = 0, down_s: float = 0.0) -> _Running:
        command = list(spec.command)
        if spec.ros:
            command += ros_arguments(spec, self._params_dir)
        env = dict(os.environ)
        env.update(self.graph.environment)
        env.update(spec.environment)
        if spec.ros:
            env[STATE_DIR_ENV] = str(self._state_dir)
        apply_transport_defaults(env)
        env["PYTHONUNBUFFERED"] = "1"
        env["RCUTILS_COLORIZED_OUTPUT"] = env.get("RCUTILS_COLORIZED_OUTPUT", "0")
        process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, env=env, start_new_session=True,
                                   preexec_fn=_die_with_parent, bufsize=0)
        reader = threading.Thread(target=self._pump, args=(spec.name, process), daemon=True)
        reader.start()
        self.say(f"[launch] started {spec.name} (pid {process.pid})")
        return _Running(spec, process, reader, restarts, down_s=down_s)

    def _pump(self, name: str, process: subprocess.Popen) -> None:
        assert process.stdout is not None
        for raw in iter(process.stdout.readline, b""):
            self.say(f"[{name}] {raw.decode(errors='replace').rstrip()}")

    def _signal_group(self, running: _Running, sig: int) -> None:
        try:
            os.killpg(running.process.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    # -- main loop ----------------------------------------------------------------------------
    def run(self) -> int:
        try:
            for spec in self.graph.nodes:
                self._running[spec.name] = self._start(spec)
            while not self._stop_requested:
                if not self._poll_once():
                    break
                self._sleep_unless_stopped(0.05)
        finally:
            self.shutdown()
        return self.exit_code

    def _poll_once(self) -> bool:
        """Handle exited nodes; False when the graph should stop."""
        for name, running in list(self._running.items()):
            code = running.process.poll()
            if code is None:
                continue
            running.reader.join(timeout=1.0)
            spec = running.spec
            died = code != 0
            description = f"exit code {code}" if code >= 0 else f"signal {signal.Signals(-code).name}"
            self.say(f"[launch] {name} {'died' if died else 'finished'} ({description})")
            wants_restart = spec.restart == "always" or (spec.restart == "on-failure" and died)
            if wants_restart and running.restarts < spec.max_restarts:
                died_at = time.monotonic()
                self._sleep_unless_stopped(spec.restart_delay_s)
                if self._stop_requested:
                    del self._running[name]
                    return False
                self.say(f"[launch] restarting {name} ({running.restarts + 1}/{spec.max_restarts})")
                self._running[name] = self._start(spec, running.restarts + 1,
                                                  running.down_s + time.monotonic() - died_at)
                self._restarted[name] = self._running[name]
                continue
            del self._running[name]
            if died:
                self.failures.append(f"{name} ({description})")
                self.exit_code = ExitCode.NODE_DIED
                return False
            if spec.on_exit == "shutdown":
                if spec.shutdown_delay_s > 0:
                    # the others finish what the ended node gave them (the last frames of a bag)
                    self.say(f"[launch] {name} ended the graph; waiting up to {spec.shutdown_delay_s:g} s for the "
                             "nodes to answer their inputs")
                    self.say(f"[launch] {self._drain(spec.shutdown_delay_s)}; stopping")
                return False
        return bool(self._running)

    def _counters(self) -> dict[str, dict]:
        """Every ROS node's saved state (agg_ros.diagnostics), by node name."""
        states = {}
        for path in self._state_dir.glob("*.counters.json"):
            try:
                state = json.loads(path.read_text())
                states[state["node"]] = state
            except (OSError, ValueError, KeyError, TypeError):
                continue                     # being replaced: read again on the next poll
        return states

    def _drain(self, limit_s: float) -> str:
        """Wait until every node has answered each input it received and no node's counters
        (a recorder's aside) have moved for SETTLE_S, then RECORDER_TAIL_S; or `limit_s` at
        most. Says which."""
        started = time.monotonic()
        deadline = started + limit_s
        last, still_since, pending = None, started, {}
        while not self._stop_requested and time.monotonic() < deadline:
            # a node that died meanwhile will answer nothing more: stop waiting, say so, fail the run
            died = {name: r.process.poll() for name, r in self._running.items() if r.process.poll() not in (None, 0)}
            if died:
                self.failures += [f"{name} (exit code {code})" for name, code in died.items()]
                self.exit_code = ExitCode.NODE_DIED
                return f"{', '.join(sorted(died))} died while the graph finished its inputs"
            states = self._counters()
            pending = {}
            for node, state in states.items():
                counters = state.get("counters", {})
                unanswered = counters.get("received", 0) - sum(counters.get(k, 0) for k in ("answered", "diagnosed",
                                                                                              "dropped"))
                if unanswered > 0 and not state.get("sink"):
                    pending[node] = unanswered
            snapshot = sorted((node, sorted(state.get("counters", {}).items()))
                              for node, state in states.items() if not state.get("sink"))
            if snapshot != last:
                last, still_since = snapshot, time.monotonic()
            if not pending and time.monotonic() - still_since >= SETTLE_S:
                self._sleep_unless_stopped(min(RECORDER_TAIL_S, max(deadline - time.monotonic(), 0)))
                return f"every node answered its inputs after {time.monotonic() - started:.1f} s"
            time.sleep(0.05)
        if self._stop_requested:
            return "stop requested"
        if pending:
            return (f"{limit_s:g} s passed with inputs unanswered: "
                    + ", ".join(f"{node} {count}" for node, count in sorted(pending.items())))
        return f"{limit_s:g} s passed"

    def shutdown(self) -> None:
        """SIGINT every node, then SIGTERM, then SIGKILL; wait for all."""
        alive = [r for r in self._running.values() if r.process.poll() is None]
        for sig, wait_s in ((signal.SIGINT, self.grace_s), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if not alive:
                break
            for running in alive:
                running.stopping = True
                self._signal_group(running, sig)
            deadline = time.monotonic() + wait_s
            while alive and time.monotonic() < deadline:
                alive = [r for r in alive if r.process.poll() is None]
                time.sleep(0.02)
            if alive and sig != signal.SIGKILL:
                escalation = "SIGTERM" if sig == signal.SIGINT else "SIGKILL"
                self.say(f"[launch] {', '.join(r.spec.name for r in alive)} still running; sending {escalation}")
        for running in self._running.values():
            # a node's children in its group that ignored signals
            self._signal_group(running, signal.SIGKILL)
            running.reader.join(timeout=1.0)
            if running.process.returncode not in (None, 0, -signal.SIGINT, -signal.SIGTERM):
                self.say(f"[launch] {running.spec.name} stopped (exit code {running.process.returncode})")
        self._running.clear()
        for running in self._restarted.values():
            self.say(self._lives_summary(running))

    def _lives_summary(self, running: _Running) -> str:
        """One line per restarted node: its lives, its time down and its counters over all lives."""
        spec = running.spec
        name = "/".join(part.strip("/") for part in (spec.namespace, spec.name) if part.strip("/"))
        head = (f"[launch] {spec.name}: {running.restarts + 1} lives, down {running.down_s:.1f} s in all (what was "
                f"published to it then never reached it)")
        try:
            state = json.loads(state_file_for(self._state_dir, "/" + name).read_text())
        except (OSError, ValueError):
            return head + "; no counters saved"
        counters = state.get("counters", {})
        return head + "; over its lives " + ", ".join(f"{key} {value}" for key, value in counters.items())
