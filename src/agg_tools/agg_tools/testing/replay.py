"""The replay-test harness behind the pytest fixtures in tests/conftest.py.

A test hands the harness the nodes to start (a graph, as `agg launch` takes it), a bag to
play and the topics to record; the harness starts everything as real processes on an
isolated ROS domain, synchronises on events (a recorder subscribed, a player finished),
and returns the decoded messages. Assertions stay in the tests.
"""

from __future__ import annotations

import itertools
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from agg_ros.environment import apply_transport_defaults

from agg_tools.bag import BagReader

__all__ = ["AggProcess", "RecordedBag", "ReplayHarness", "isolated_ros_environment", "read_bag_messages"]

# After a node logged its last answer: the results are on their way to the recorder and the
# node's next counters status (published every second, agg_ros.diagnostics) counts them.
ANSWER_GRACE_S = 2.0

# Domains 1-100 by process and counter: parallel test processes and consecutive tests do
# not see each other's graphs.
_domain_counter = itertools.count()


def _next_domain_id() -> int:
    """The next domain of this process. Under pytest-xdist each worker (gw0, gw1, ...) takes
    its own block of 1-100, so two workers' graphs can never share a domain; otherwise the
    process id spreads parallel runs over the range."""
    worker, workers = os.environ.get("PYTEST_XDIST_WORKER", ""), os.environ.get("PYTEST_XDIST_WORKER_COUNT", "")
    if worker.startswith("gw") and worker[2:].isdigit() and workers.isdigit() and 1 < int(workers) <= 100:
        block = 100 // int(workers)
        return 1 + int(worker[2:]) % int(workers) * block + next(_domain_counter) % block
    return 1 + (os.getpid() * 7 + next(_domain_counter)) % 100


def isolated_ros_environment(base: dict[str, str] | None = None, domain_id: int | None = None) -> dict[str, str]:
    env = dict(os.environ if base is None else base)
    if domain_id is None:
        domain_id = _next_domain_id()
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    apply_transport_defaults(env)
    env["PYTHONUNBUFFERED"] = "1"
    return env


class AggProcess:
    """A child process (an `agg` verb or a launch) whose output lines are collected."""

    def __init__(self, argv: list[str], env: dict[str, str], cwd: Path, name: str):
        self.name = name
        self.argv = argv
        self.lines: list[str] = []
        self._condition = threading.Condition()
        self.process = subprocess.Popen(argv, env=env, cwd=cwd, stdin=subprocess.DEVNULL,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        start_new_session=True)
        self._reader = threading.Thread(target=self._pump, daemon=True)
        self._reader.start()

    def _pump(self) -> None:
        assert self.process.stdout is not None
        for raw in iter(self.process.stdout.readline, b""):
            with self._condition:
                self.lines.append(raw.decode(errors="replace").rstrip("\n"))
                self._condition.notify_all()
        with self._condition:
            self._condition.notify_all()

    @property
    def output(self) -> str:
        with self._condition:
            return "\n".join(self.lines)

    def wait_for_line(self, text: str | re.Pattern, timeout_s: float = 30.0, *, count: int = 1) -> str:
        """Block until `count` output lines contain `text` (or match the pattern anywhere: a
        node's answer line told apart from a diagnostic that quotes its words); the last of
        them is returned. AssertionError on timeout or exit."""
        deadline = time.monotonic() + timeout_s
        shown = text.pattern if isinstance(text, re.Pattern) else text
        what = repr(shown) if count == 1 else f"{count} lines with {shown!r}"
        found = text.search if isinstance(text, re.Pattern) else (lambda line: text in line)
        with self._condition:
            while True:
                matching = [line for line in self.lines if found(line)]
                if len(matching) >= count:
                    return matching[count - 1]
                if self.process.poll() is not None and not self._reader.is_alive():
                    raise AssertionError(f"{self.name} exited ({self.process.returncode}) before printing "
                                         f"{what} ({len(matching)} so far):\n{self.output_unlocked()}")
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise AssertionError(f"{self.name} did not print {what} within {timeout_s} s "
                                         f"({len(matching)} so far):\n{self.output_unlocked()}")
                self._condition.wait(min(remaining, 0.1))

    def output_unlocked(self) -> str:
        return "\n".join(self.lines[-60:])

    def wait(self, timeout_s: float = 60.0) -> int:
        try:
            code = self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.dump_stacks_and_kill()
            raise AssertionError(f"{self.name} did not exit within {timeout_s} s (its threads' stacks at the "
                                 f"end, from faulthandler):\n{self.output}") from None
        self._reader.join(timeout=5.0)
        return code

    def interrupt(self, timeout_s: float = 60.0) -> int:
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGINT)
        return self.wait(timeout_s)

    def dump_stacks_and_kill(self) -> None:
        """SIGABRT first: `agg` enables faulthandler, which prints every thread's Python stack
        on it, so a hang shows where it hung (a rare teardown hang was seen only in CI)."""
        if self.process.poll() is None:
            try:
                os.kill(self.process.pid, signal.SIGABRT)
                self.process.wait(timeout=5)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
        self.kill()
        self._reader.join(timeout=5.0)

    def kill(self) -> None:
        if self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.process.wait(timeout=10)


@dataclass
class RecordedBag:
    """Decoded messages of a recorded bag: topic -> [(log_time_ns, message), ...] in order."""

    path: Path
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)

    def of(self, topic: str) -> list[Any]:
        return [message for _, message in self.messages.get(topic, [])]

    def count(self, topic: str) -> int:
        return len(self.messages.get(topic, []))

    def statuses(self, topic: str = "/diagnostics") -> list[Any]:
        """Every DiagnosticStatus recorded on `topic`, in order."""
        return [status for array in self.of(topic) for status in array.status]

    def counters(self, topic: str = "/diagnostics", node: str | None = None) -> dict[str, int]:
        """The last `<node>: counters` status (received, answered, diagnosed, dropped, ...), of
        the node with that fully qualified name (e.g. "/seg3d/stockpile_seg3d") when a graph
        has several."""
        name = None if node is None else f"{node}: counters"
        matching = [s for s in self.statuses(topic) if s.name.endswith(": counters") and name in (None, s.name)]
        if not matching:
            raise AssertionError(f"{self.path}: no counters of {node or 'any node'} on {topic}")
        last = matching[-1]
        return {kv.key: int(kv.value) for kv in last.values}


def read_bag_messages(path: Path, topics: Iterable[str] | None = None) -> RecordedBag:
    """Decode every message of a bag with rclpy's deserializer (types resolved like the
    player does, generated from the bag's schemas when not installed)."""
    from agg_tools.ros.types import decoded_messages

    recorded = RecordedBag(Path(path))
    for topic, log_time_ns, decoded in decoded_messages(path, None if topics is None else list(topics)):
        recorded.messages.setdefault(topic, []).append((log_time_ns, decoded))
    return recorded


class ReplayHarness:
    """Runs nodes, a recorder and a player as processes on one isolated ROS domain."""

    def __init__(self, workdir: Path, env: dict[str, str] | None = None):
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.env = env if env is not None else isolated_ros_environment()
        self._processes: list[AggProcess] = []
        self._counter = itertools.count()

    # -- processes -----------------------------------------------------------------------------
    def agg(self, *args: str, name: str | None = None) -> AggProcess:
        argv = [sys.executable, "-m", "agg_tools.cli.main", *map(str, args)]
        process = AggProcess(argv, self.env, self.workdir, name or f"agg {args[0]}")
        self._processes.append(process)
        return process

    def run_agg(self, *args: str, timeout_s: float = 120.0) -> tuple[int, str]:
        process = self.agg(*args)
        code = process.wait(timeout_s)
        return code, process.output

    def launch(self, graph: dict[str, Any] | Path, *extra: str) -> AggProcess:
        """`agg launch` of a graph given as a dict (written to a file) or a file."""
        if isinstance(graph, dict):
            path = self.workdir / f"graph_{next(self._counter)}.yaml"
            path.write_text(yaml.safe_dump(graph, sort_keys=False))
            graph = path
        return self.agg("launch", str(graph), *extra, name=f"launch {Path(graph).name}")

    def start_recorder(self, topics: Iterable[str], output: Path | None = None, *, ready_timeout_s: float = 60.0,
                       wait_for_topics: bool = True) -> tuple[AggProcess, Path]:
        """`agg record` of `topics`; returns once it subscribed to each (publishers must exist)."""
        topics = list(topics)
        output = output or self.workdir / f"recorded_{next(self._counter)}"
        recorder = self.agg("record", "-o", str(output), *topics, name="recorder")
        if wait_for_topics:
            for topic in topics:
                recorder.wait_for_line(f"recording {topic} ", ready_timeout_s)
        return recorder, output

    def stop_recorder(self, recorder: AggProcess, output: Path) -> RecordedBag:
        code = recorder.interrupt()
        if code != 0:
            raise AssertionError(f"recorder exited with {code}:\n{recorder.output}")
        return read_bag_messages(output)

    def play(self, bag: Path, *args: str, timeout_s: float = 300.0) -> tuple[int, str]:
        """`agg play`; it waits (up to 60 s unless args say otherwise) for subscribers."""
        if "--wait-for-subscribers" not in args:
            args = (*args, "--wait-for-subscribers", "60")
        return self.run_agg("play", str(bag), *args, timeout_s=timeout_s)

    def replay(self, bag: Path, record_topics: Iterable[str], *, graph: dict[str, Any] | Path | None = None,
               play_args: Iterable[str] = (), ready_line: str | None = None,
               timeout_s: float = 300.0, settle_s: float = 0.0,
               answered: tuple[str | re.Pattern, int] | None = None) -> RecordedBag:
        """Start `graph`, record `record_topics`, play `bag`, stop all; the decoded recording.

        The recorder subscribes as soon as the topics' publishers exist (the nodes of the
        graph, or the player for the bag's own topics): with wait_for_topics the harness
        waits for the node publishers before playing, so no early result is missed.
        settle_s: time the nodes get after the last message to publish their last results.
        answered: (text, count): instead of sleeping settle_s, wait (up to settle_s) until the
        graph has logged `count` lines containing `text` (a node's line per answered message,
        logged after it published), then ANSWER_GRACE_S for the recorder to receive the last
        results and a counters status that includes them. A slow machine then gets all the
        time it needs and a fast one none it does not.
        """
        if answered is not None and graph is None:
            raise ValueError("answered needs a graph whose output to watch")
        launch = self.launch(graph) if graph is not None else None
        try:
            if launch is not None and ready_line:
                launch.wait_for_line(ready_line, timeout_s=60.0)
            # the player publishes relative bag topics ('AAA') in the root namespace
            bag_topics = {t if t.startswith("/") else "/" + t for t in BagReader(bag).topics}
            node_topics = [t for t in record_topics if t not in bag_topics]
            recorder, output = self.start_recorder(record_topics, wait_for_topics=False)
            for topic in node_topics:
                recorder.wait_for_line(f"recording {topic} ", 60.0)
            code, text = self.play(bag, *play_args, timeout_s=timeout_s)
            if code != 0:
                raise AssertionError(f"agg play exited with {code}:\n{text}")
            if answered is not None:
                text, count = answered
                launch.wait_for_line(text, timeout_s=settle_s, count=count)
                time.sleep(ANSWER_GRACE_S)
            else:
                time.sleep(settle_s)
            return self.stop_recorder(recorder, output)
        finally:
            if launch is not None:
                launch.interrupt()

    def close(self) -> None:
        for process in self._processes:
            if process.process.poll() is None:
                process.kill()
