"""The documentation's generated parts are current, and its links lead somewhere."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_node_graph_and_cli_pages_are_current(ros_env):
    """`agg docs --check` starts every node with its defaults and compares what it declares
    (topics, types, QoS, services, parameters) with docs/nodes, the graph files with
    docs/graphs and every verb's --help with docs/cli.md."""
    run = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "docs", "--check"], cwd=REPO, env=ros_env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr


def test_a_changed_declaration_makes_its_page_stale(tmp_path):
    from agg_tools.cli.docs import MARKER, render_interface
    from agg_tools.ros.introspect import Endpoint, NodeInterface, ParameterInfo

    interface = NodeInterface("n", "agg_x", "n", "agg_x.ros.n_node",
                              subscriptions=[Endpoint("/in", "sensor_msgs/msg/Image", "best effort, volatile, keep last 5")],
                              parameters=[ParameterInfo("rate", "float", 2.0, "frames per second | or so")])
    page = render_interface(interface)
    assert page.startswith(MARKER)
    assert "| `/in` | `sensor_msgs/msg/Image` | best effort, volatile, keep last 5 |" in page
    assert "| `rate` | float | `2.0` | frames per second \\| or so |" in page      # a pipe cannot break the table
    changed = render_interface(NodeInterface("n", "agg_x", "n", "agg_x.ros.n_node", subscriptions=interface.subscriptions,
                                             parameters=[ParameterInfo("rate", "float", 3.0, "frames per second")]))
    assert changed != page


def test_every_relative_link_in_the_readme_and_docs_resolves():
    broken = []
    for page in [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
            if "://" in target:
                continue
            if not (page.parent / target).exists():
                broken.append(f"{page.relative_to(REPO)}: {target}")
    assert not broken, broken


def test_the_readme_is_an_entrance_not_a_notebook():
    text = (REPO / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    # current figures only: dates belong to the results page, the changelog and the notebook
    assert len(re.findall(r"20\d\d-\d\d-\d\d", text)) <= 2


def test_a_parameter_defaulting_to_none_is_declared_typed_and_unset():
    """`X | None = None` fields are parameters of type X without a value: None end to end,
    no sentinel such as -1; set, they are typed like any other."""
    from dataclasses import dataclass

    import rclpy
    from agg_ros.params import declare_dataclass_parameters
    from rcl_interfaces.msg import ParameterType
    from rclpy.node import Node

    @dataclass(frozen=True)
    class Settings:
        side_px: int | None = None
        floor: float | None = None
        name: str = "run"

    rclpy.init(args=["--ros-args", "-p", "floor:=0.7"])
    try:
        node = Node("declares_optional")
        values = declare_dataclass_parameters(node, Settings, {"side_px": "a side"})
        assert values == Settings(side_px=None, floor=0.7, name="run")
        side, floor = node.describe_parameters(["side_px", "floor"])
        assert (side.type, floor.type) == (ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
