"""Two hosts on one machine: a rig and a server network namespace joined by a veth pair.
The player (the rig's capture side) runs on the rig; three_view and the recorder on the
server; DDS discovers across the link with the shipped transport profile."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from agg_tools.testing import read_bag_messages
from agg_tools.testing.replay import AggProcess, isolated_ros_environment

REPO = Path(__file__).resolve().parents[1]
CONVEYOR_BAG = REPO / "bags" / "sim_conveyor"


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@pytest.fixture
def two_hosts():
    suffix = os.getpid() % 100_000
    rig, server = f"aggrig{suffix}", f"aggsrv{suffix}"
    veths = {rig: f"vr{suffix}", server: f"vs{suffix}"}
    try:
        _ip("netns", "add", rig)
        _ip("netns", "add", server)
    except (FileNotFoundError, subprocess.CalledProcessError) as error:
        for ns in (rig, server):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        detail = getattr(error, "stderr", "") or error
        pytest.skip(f"network namespaces are not available here (needs root and iproute2): {detail}")
    try:
        _ip("link", "add", veths[rig], "type", "veth", "peer", "name", veths[server])
        for index, ns in enumerate((rig, server), start=1):
            _ip("link", "set", veths[ns], "netns", ns)
            _ip("-n", ns, "addr", "add", f"10.231.7.{index}/24", "dev", veths[ns])
            _ip("-n", ns, "link", "set", veths[ns], "up")
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", veths[ns])   # DDS discovery multicast
        yield {"rig": rig, "server": server, "server_veth": veths[server]}
    finally:
        for ns in (rig, server):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def _rx_bytes(namespace: str, device: str) -> int:
    done = subprocess.run(["ip", "netns", "exec", namespace, "cat", f"/sys/class/net/{device}/statistics/rx_bytes"],
                          capture_output=True, text=True, check=True)
    return int(done.stdout)


def test_replay_across_two_hosts(two_hosts, tmp_path):
    env = isolated_ros_environment()
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"          # the hosts are on one subnet, not localhost
    processes = []

    def run(namespace: str, name: str, *args: str) -> AggProcess:
        argv = ["ip", "netns", "exec", namespace, sys.executable, "-m", "agg_tools.cli.main", *args]
        process = AggProcess(argv, env, tmp_path, name)
        processes.append(process)
        return process

    graph = tmp_path / "server.yaml"
    graph.write_text(json.dumps({"nodes": [{"name": "three_view", "package": "agg_recon3d", "executable": "three_view",
                                            "namespace": "conveyor"}]}))
    output = tmp_path / "results"
    try:
        server = run(two_hosts["server"], "server", "launch", str(graph))
        server.wait_for_line("three-view rig on", 60)
        recorder = run(two_hosts["server"], "recorder", "record", "-o", str(output), "/conveyor/particle_volume")
        recorder.wait_for_line("recording /conveyor/particle_volume", 60)
        received_before = _rx_bytes(two_hosts["server"], two_hosts["server_veth"])
        player = run(two_hosts["rig"], "player", "play", str(CONVEYOR_BAG), "--wait-for-subscribers", "60")
        assert player.wait(180) == 0, player.output
        time.sleep(3.0)
        assert recorder.interrupt() == 0, recorder.output
        received = _rx_bytes(two_hosts["server"], two_hosts["server_veth"]) - received_before
    finally:
        for process in processes:
            if process.process.poll() is None:
                process.interrupt()
    truth = json.loads((CONVEYOR_BAG / "ground_truth.json").read_text())
    volumes = read_bag_messages(output).of("/conveyor/particle_volume")
    assert len(volumes) == sum(1 for t in truth["triplets"] if t["kind"] == "rock")
    images_bytes = sum(480 * 360 * 3 for t in truth["triplets"] for _ in range(3))
    assert received > images_bytes, f"only {received} bytes crossed the link"   # over the veth, not shared memory
