"""The replay-test harness itself (agg_tools.testing): the ROS domains it hands out, in one
process and on parallel pytest-xdist workers, and its waits on a process's output lines,
which the node replays use instead of fixed sleeps."""

from __future__ import annotations

import re
import sys

import pytest
from agg_tools.testing import replay
from agg_tools.testing.replay import AggProcess


def _domains(monkeypatch, worker: str | None, workers: str | None, count: int = 250) -> set[int]:
    for name, value in (("PYTEST_XDIST_WORKER", worker), ("PYTEST_XDIST_WORKER_COUNT", workers)):
        if value is None:
            monkeypatch.delenv(name, raising=False)
        else:
            monkeypatch.setenv(name, value)
    return {int(replay.isolated_ros_environment(base={})["ROS_DOMAIN_ID"]) for _ in range(count)}


def test_parallel_workers_never_share_a_domain(monkeypatch):
    first, second = _domains(monkeypatch, "gw0", "2"), _domains(monkeypatch, "gw1", "2")
    assert first and second and not first & second
    assert first | second <= set(range(1, 101))
    assert len(first) == len(second) == 50                       # each worker cycles through its own block
    thirds = [_domains(monkeypatch, f"gw{index}", "3") for index in range(3)]
    assert not (thirds[0] & thirds[1] or thirds[1] & thirds[2] or thirds[0] & thirds[2])


def test_one_process_uses_the_whole_range_and_an_explicit_domain_is_kept(monkeypatch):
    alone = _domains(monkeypatch, None, None)
    assert alone <= set(range(1, 101)) and len(alone) == 100
    assert _domains(monkeypatch, "gw0", "1") <= set(range(1, 101))          # one worker: as one process
    assert replay.isolated_ros_environment(base={}, domain_id=151)["ROS_DOMAIN_ID"] == "151"


def _printer(tmp_path, script: str) -> AggProcess:
    return AggProcess([sys.executable, "-u", "-c", script], {"PATH": "/usr/bin:/bin"}, tmp_path, "printer")


def test_wait_for_line_counts_lines_and_tells_an_answer_from_a_diagnostic(tmp_path):
    process = _printer(tmp_path, "import time\n"
                                 "for n in range(3):\n"
                                 "    print(f'cloud at {n} ns: 12 finite points, fewer than the 30 needed')\n"
                                 "    print(f'cloud at {n} ns: 2000 points, 7 rocks')\n"
                                 "    time.sleep(0.05)\n"
                                 "time.sleep(30)\n")
    try:
        answer = re.compile(r"cloud at \d+ ns: \d+ points, \d+ rocks")
        assert process.wait_for_line(answer, 10, count=3) == "cloud at 2 ns: 2000 points, 7 rocks"
        assert process.wait_for_line("cloud at", 10, count=6).endswith("7 rocks")    # a substring counts both
        with pytest.raises(AssertionError, match=r"did not print 4 lines with .* \(3 so far\)"):
            process.wait_for_line(answer, 0.5, count=4)
    finally:
        process.kill()


def test_wait_for_line_names_the_lines_seen_when_the_process_exits(tmp_path):
    process = _printer(tmp_path, "print('image at 5 ns: 3 rocks, scale ball')")
    with pytest.raises(AssertionError, match=r"exited \(0\) before printing 2 lines with .* \(1 so far\)"):
        process.wait_for_line("rocks, scale", 10, count=2)


def test_replay_wants_a_graph_to_watch_for_answers(tmp_path):
    harness = replay.ReplayHarness(tmp_path, {})
    with pytest.raises(ValueError, match="answered needs a graph"):
        harness.replay(tmp_path / "bag", ["/x"], answered=("rocks", 1))
