"""`agg launch`: processes with parameters and remappings, prefixed logs, clean shutdown."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from agg_core.errors import ExitCode
from agg_tools.testing import read_bag_messages
from agg_tools.testing.bags import write_image_bag


def _descendants(pid: int) -> list[int]:
    try:
        return [p.pid for p in psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def _alive(pids: list[int]) -> list[int]:
    alive = []
    for pid in pids:
        try:
            process = psutil.Process(pid)
            if process.status() != psutil.STATUS_ZOMBIE:
                alive.append(pid)
        except psutil.NoSuchProcess:
            pass
    return alive


def test_graph_of_player_and_recorder_nodes(harness, tmp_path):
    """The bag_player and bag_recorder nodes in a graph, with namespace and remapping."""
    bag = write_image_bag(tmp_path / "images", count=20, width=64, height=48, rate_hz=100.0)
    out = tmp_path / "recorded"
    graph = {"name": "rig", "nodes": [
        {"name": "recorder", "package": "agg_capture", "executable": "bag_recorder",
         "parameters": {"output": str(out), "topics": ["/rig/camera/image"]}},
        {"name": "player", "package": "agg_capture", "executable": "bag_player", "namespace": "/rig",
         "parameters": {"bag": str(bag), "rate": 2.0},
         "remappings": {"/camera/image_raw": "camera/image"}, "on_exit": "shutdown"},
    ]}
    launch = harness.launch(graph)
    code = launch.wait(120)
    assert code == 0, launch.output
    assert "[player]" in launch.output and "[recorder]" in launch.output
    assert "[launch] player finished (exit code 0)" in launch.output
    recorded = read_bag_messages(out)
    assert recorded.count("/rig/camera/image") == 20


def test_sigint_stops_every_node_and_leaves_no_orphan(harness):
    graph = {"nodes": [
        {"name": f"sleeper{i}", "command": [sys.executable, "-c",
                                             "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                                             "print('up', flush=True); time.sleep(600)"]}
        for i in range(2)
    ] + [{"name": "echo", "command": ["agg", "echo", "/never", "--timeout", "600"]}]}
    launch = harness.launch(graph, "--grace", "1")
    for i in range(2):
        launch.wait_for_line(f"[sleeper{i}] up")
    launch.wait_for_line("[launch] started echo")
    time.sleep(1.0)
    children = _descendants(launch.process.pid)
    assert len(children) >= 3
    launch.process.send_signal(signal.SIGINT)
    assert launch.wait(30) == 0, launch.output
    assert _alive(children) == []
    assert "still running; sending SIGTERM" in launch.output  # the sleepers ignored SIGINT


def test_launcher_killed_hard_takes_its_nodes_along(harness):
    graph = {"nodes": [{"name": "sleeper", "command": [sys.executable, "-c",
                                                        "import time; print('up', flush=True); time.sleep(600)"]}]}
    launch = harness.launch(graph)
    launch.wait_for_line("[sleeper] up")
    children = _descendants(launch.process.pid)
    launch.process.kill()
    launch.wait(10)
    deadline = time.monotonic() + 10
    while _alive(children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _alive(children) == []


def test_node_that_dies_stops_the_graph_with_an_error(harness):
    graph = {"nodes": [
        {"name": "crasher", "command": [sys.executable, "-c", "import sys; print('bye', flush=True); sys.exit(3)"]},
        {"name": "sleeper", "command": [sys.executable, "-c", "import time; time.sleep(600)"]},
    ]}
    launch = harness.launch(graph, "--grace", "2")
    assert launch.wait(60) == ExitCode.NODE_DIED
    assert "[launch] crasher died (exit code 3)" in launch.output
    assert "node died: crasher (exit code 3)" in launch.output


def test_nodes_stopped_while_still_importing_stop_without_a_traceback(harness):
    """A node that dies at once stops the graph while the package nodes started beside it are
    still importing (the multiview node's imports take seconds): they end quietly, so the one
    reason in the output is the dead node's (each printed a KeyboardInterrupt traceback)."""
    graph = {"nodes": [
        {"name": "crasher", "command": [sys.executable, "-c", "import sys, time; time.sleep(0.5); sys.exit(3)"]},
        {"name": "recon", "package": "agg_recon3d", "executable": "multiview_reconstruction"},
    ]}
    launch = harness.launch(graph, "--grace", "10")
    assert launch.wait(60) == ExitCode.NODE_DIED
    assert "node died: crasher (exit code 3)" in launch.output
    assert "Traceback" not in launch.output and "KeyboardInterrupt" not in launch.output, launch.output


def test_an_interrupt_while_starting_cannot_be_caught_and_turned_into_a_traceback():
    """CI once printed "ImportError: initialization failed" over the graph's reason: the SIGINT
    landed while Open3D's pybind11 module was initialising, which catches any exception raised
    there, SystemExit included, and re-raises it as ImportError. The starting handler must end
    the process itself, whatever code is running when the signal comes."""
    swallowing_start = ("import os, signal, time, agg_tools.node_entry\n"
                        "try:\n"
                        "    os.kill(os.getpid(), signal.SIGINT); time.sleep(2)\n"
                        "except BaseException as error:\n"
                        "    raise ImportError('initialization failed') from error\n"
                        "print('still starting', flush=True)\n")
    result = subprocess.run([sys.executable, "-c", swallowing_start], capture_output=True, text=True, timeout=30)
    assert (result.returncode, result.stdout, result.stderr) == (130, "", "")


def test_a_node_whose_context_is_shut_down_while_it_is_built_stops_quietly():
    """The window after rclpy.init: on SIGINT its signal thread shuts the context down, and if
    that lands while the node is being built, creating its entities fails (RCLError: the given
    context is not valid) before Python's KeyboardInterrupt is raised. Played here without the
    signal's timing: the factory shuts the context down as that thread does, then builds. Stopped,
    not broken: exit 0 and no traceback, like a SIGINT while spinning."""
    build_after_shutdown = ("import rclpy\n"
                            "from rclpy.node import Node\n"
                            "from agg_ros.node import run_node\n"
                            "def build():\n"
                            "    rclpy.get_default_context()._Context__context.shutdown()   # the signal thread\n"
                            "    return Node('built_after_the_context_was_shut_down')\n"
                            "raise SystemExit(run_node(build, []))\n")
    result = subprocess.run([sys.executable, "-c", build_after_shutdown], capture_output=True, text=True, timeout=60)
    assert (result.returncode, result.stderr) == (0, ""), result.stderr


def test_a_signal_shutting_the_context_down_during_the_final_shutdown_is_no_error():
    """CI's other window: rclpy's signal thread calls rcl_shutdown without the context's lock,
    between try_shutdown's ok() and its shutdown(), which then raises "rcl_shutdown already
    called". Played here in that order (the context's own rcl handle shut down first); an
    error while the context is still up is still raised."""
    start = "import rclpy\nfrom agg_ros import node\nrclpy.init(args=[])\ninner = rclpy.get_default_context()._Context__context\n"
    signal_thread_first = ("def shut_down_by_the_signal_thread_first():\n"
                           "    inner.shutdown()      # the signal thread\n"
                           "    inner.shutdown()      # try_shutdown's own, after its ok()\n"
                           "rclpy.try_shutdown = shut_down_by_the_signal_thread_first\n"
                           "node._shutdown_unless_a_signal_did()\n"
                           "print('quiet', flush=True)\n")
    still_up = ("def broken():\n"
                "    raise RuntimeError('still up')\n"
                "rclpy.try_shutdown = broken\n"
                "node._shutdown_unless_a_signal_did()\n")
    for script, expected in ((signal_thread_first, "quiet"), (still_up, "RuntimeError: still up")):
        result = subprocess.run([sys.executable, "-c", start + script], capture_output=True, text=True, timeout=60)
        assert expected in result.stdout + result.stderr, result.stderr
        assert result.returncode == (0 if expected == "quiet" else 1), result.stderr


def test_restart_policy_brings_a_node_back(harness, tmp_path):
    marker = tmp_path / "runs"
    script = (f"import pathlib, sys; p = pathlib.Path({str(marker)!r}); n = len(p.read_text()) if p.exists() else 0; "
              "p.write_text('x' * (n + 1)); print(f'run {n + 1}', flush=True); sys.exit(1 if n < 2 else 0)")
    graph = {"nodes": [{"name": "flaky", "command": [sys.executable, "-c", script], "restart": "on-failure",
                        "max_restarts": 5, "restart_delay_s": 0.1, "on_exit": "shutdown"}]}
    launch = harness.launch(graph)
    assert launch.wait(60) == 0, launch.output
    assert launch.output.count("[launch] restarting flaky") == 2
    assert "[flaky] run 3" in launch.output


def test_restarts_exhausted_is_a_failure(harness):
    graph = {"nodes": [{"name": "broken", "command": [sys.executable, "-c", "raise SystemExit(2)"],
                        "restart": "always", "max_restarts": 1, "restart_delay_s": 0.1}]}
    launch = harness.launch(graph)
    assert launch.wait(60) == ExitCode.NODE_DIED


@pytest.mark.parametrize("content,reason", [
    ("nodes: [", "not valid YAML at line"),
    ("nodes: []", "'nodes' must be a non-empty list"),
    ("nodes:\n  - name: a\n    package: agg_capture\n    executable: nope\n", "has no executable 'nope'"),
    ("nodes:\n  - name: a\n    package: no_such_pkg\n    executable: x\n", "package 'no_such_pkg' is not installed"),
    ("nodes:\n  - name: a\n    command: [x]\n    restart: sometimes\n", "'restart' must be one of"),
    ("nodes:\n  - name: a\n    command: [x]\n  - name: a\n    command: [y]\n", "duplicate node name"),
    ("nodes:\n  - name: a\n    command: [x]\n    colour: red\n", "unknown key(s) colour"),
])
def test_malformed_graph_files(harness, tmp_path, content, reason):
    path = tmp_path / "graph.yaml"
    path.write_text(content)
    code, output = harness.run_agg("launch", str(path))
    assert code == ExitCode.BAD_GRAPH_FILE
    assert reason in output
    assert "Traceback" not in output
    assert len(output.strip().splitlines()) == 1


@pytest.mark.parametrize("graph", sorted((Path(__file__).resolve().parents[1] / "graphs").glob("*.yaml")),
                         ids=lambda p: p.name)
def test_every_shipped_graph_validates(graph):
    done = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "launch", "--check", str(graph)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


def test_inline_parameters_of_a_graph_node():
    """The settings tools take from a shipped graph: the one node running an executable."""
    from agg_core.errors import GraphFileError
    from agg_tools.launch.graph import inline_parameters, load_graph

    graph = load_graph(Path(__file__).resolve().parents[1] / "graphs" / "lidar_stockpile.yaml")
    completion = inline_parameters(graph, "shape_completion")
    assert completion["smooth_partial_neighbours"] == 10 and completion["sp_threshold"] == 0.75
    with pytest.raises(GraphFileError, match="has 0 multiview_reconstruction nodes, need one"):
        inline_parameters(graph, "multiview_reconstruction")


def test_stop_from_a_signal_handler_ends_the_loop_and_any_wait():
    """request_stop is what the launcher's SIGINT handler calls: from a real signal handler it
    must end the main loop at once, and later waits must not sleep. (The old Event.set() there
    could deadlock against the main thread's own Event.wait(): a race no test provokes on
    demand, so this checks the flag-based stop works, not the race's absence.)"""
    import os
    import threading

    from agg_tools.launch import Supervisor
    from agg_tools.launch.graph import parse_graph

    sleeper = [sys.executable, "-c", "import time; time.sleep(600)"]
    graph = parse_graph({"nodes": [{"name": "sleeper", "command": sleeper}]}, base=Path("."))
    supervisor = Supervisor(graph, grace_s=1.0, output=lambda line: None)
    previous = signal.signal(signal.SIGUSR1, supervisor.request_stop)
    try:
        threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGUSR1)).start()
        started = time.monotonic()
        assert supervisor.run() == ExitCode.OK
        assert time.monotonic() - started < 5.0
        before = time.monotonic()
        supervisor._sleep_unless_stopped(30.0)  # already stopped: returns at once
        assert time.monotonic() - before < 0.5
    finally:
        signal.signal(signal.SIGUSR1, previous)


@pytest.mark.parametrize("graph", sorted((Path(__file__).resolve().parents[1] / "graphs").glob("*.yaml")),
                         ids=lambda p: p.name)
def test_every_graph_has_its_ros2_launch_file_in_step(graph):
    """src/agg_tools/ros2_launch/<graph>.launch.yaml is generated from the graph (`agg docs`) and
    says the same: each ROS node's package, executable, namespace, parameters and remappings,
    each command's words, on_exit shutdown, in the graph's order; every package/executable
    pair is a console script that is installed."""
    import shlex

    import yaml
    from agg_tools.launch.graph import resolve_executable
    from agg_tools.launch.ros2 import ros2_launch_text

    launch_file = graph.parents[1] / "src" / "agg_tools" / "ros2_launch" / f"{graph.stem}.launch.yaml"
    assert launch_file.is_file(), f"{launch_file} missing: run `agg docs`"
    assert launch_file.read_text() == ros2_launch_text(graph, f"graphs/{graph.name}"), "stale: run `agg docs`"
    actions = yaml.safe_load(launch_file.read_text())["launch"]
    document = yaml.safe_load(graph.read_text())
    entries = [a for a in actions if "node" in a or "executable" in a]
    assert len(entries) == len(document["nodes"])
    for action, entry in zip(entries, document["nodes"]):
        if "command" in entry:
            assert shlex.split(action["executable"]["cmd"]) == [str(w) for w in entry["command"]]
            continue
        node = action["node"]
        assert (node["pkg"], node["exec"], node["name"]) == (entry["package"], entry["executable"], entry["name"])
        resolve_executable(node["pkg"], node["exec"])
        assert node.get("namespace", "") == entry.get("namespace", "")
        params = {p["name"]: p["value"] for p in node.get("param", [])}
        assert params == {k: ("" if v == [] else v) for k, v in (entry.get("parameters") or {}).items()}
        assert {r["from"]: r["to"] for r in node.get("remap", [])} == (entry.get("remappings") or {})
        assert (node.get("on_exit") == "shutdown") == (entry.get("on_exit") == "shutdown")


def test_a_graph_ends_once_its_nodes_have_answered_every_input(tmp_path):
    """After a node with on_exit shutdown ends, the supervisor waits for the nodes' counters
    (agg_ros.diagnostics' state files) to account for every input and stand still, not for a
    fixed time: a node still working holds the graph up to shutdown_delay_s, a recorder's
    ever-moving counters do not, and a node that never answers is named when the time runs out."""
    import json
    import threading

    from agg_tools.launch import Supervisor
    from agg_tools.launch.graph import parse_graph
    from agg_tools.launch.supervisor import RECORDER_TAIL_S, SETTLE_S

    graph = parse_graph({"nodes": [{"name": "idle", "command": [sys.executable, "-c", "pass"]}]}, base=Path("."))
    supervisor = Supervisor(graph, output=lambda line: None)
    state_dir = supervisor._state_dir

    def write(node, received, answered, sink=False):
        path = state_dir / f"{node}.counters.json"
        path.with_suffix(".tmp").write_text(json.dumps({"node": f"/{node}", "lives": 1, "sink": sink, "counters": {
            "received": received, "answered": answered, "diagnosed": 0, "dropped": 0}}))
        path.with_suffix(".tmp").replace(path)

    write("segmenter", 3, 1)
    write("recorder", 10, 10, sink=True)
    stop = threading.Event()

    def work():
        for step in range(40):                       # the recorder's counters move all along
            write("recorder", 11 + step, 11 + step, sink=True)
            if step == 20:                           # 2 s on, the segmenter answers its last inputs
                write("segmenter", 3, 3)
            if stop.wait(0.1):
                return

    worker = threading.Thread(target=work)
    worker.start()
    started = time.monotonic()
    said = supervisor._drain(60.0)
    elapsed = time.monotonic() - started
    stop.set()
    worker.join()
    assert said.startswith("every node answered its inputs"), said
    assert 2.0 + SETTLE_S + RECORDER_TAIL_S - 0.3 <= elapsed < 2.0 + SETTLE_S + RECORDER_TAIL_S + 2.0

    write("segmenter", 5, 3)                         # two inputs never answered
    started = time.monotonic()
    said = supervisor._drain(1.5)
    assert said == "1.5 s passed with inputs unanswered: /segmenter 2"
    assert 1.4 <= time.monotonic() - started < 3.0


def test_a_node_that_dies_while_the_graph_finishes_ends_the_wait_and_fails_the_run():
    """A node that dies during the wait for the others' inputs answers nothing more: the wait
    ends at once, names it, and the launcher exits NODE_DIED, not after shutdown_delay_s."""
    from agg_tools.launch import Supervisor
    from agg_tools.launch.graph import parse_graph

    graph = parse_graph({"nodes": [
        {"name": "player", "command": [sys.executable, "-c", "pass"], "on_exit": "shutdown", "shutdown_delay_s": 60},
        {"name": "worker", "command": [sys.executable, "-c", "import sys, time; time.sleep(2); sys.exit(3)"]},
    ]}, base=Path("."))
    import json

    lines = []
    supervisor = Supervisor(graph, grace_s=1.0, output=lines.append)
    # the worker's counters: an input it has not answered (so the graph waits for it)
    (supervisor._state_dir / "worker.counters.json").write_text(json.dumps({"node": "/worker", "lives": 1, "counters": {
        "received": 1, "answered": 0, "diagnosed": 0, "dropped": 0}}))
    started = time.monotonic()
    assert supervisor.run() == ExitCode.NODE_DIED
    assert time.monotonic() - started < 20.0
    assert any("worker died while the graph finished its inputs" in line for line in lines), lines
    assert supervisor.failures == ["worker (exit code 3)"]
