"""Graph files: which nodes to start, with parameters, remappings, namespaces, restarts.

    name: demo                       # optional
    environment: {KEY: value}        # optional, for every node
    nodes:
      - name: player                 # node name (also the log prefix); unique
        package: agg_capture         # a ROS package of this workspace ...
        executable: bag_player       # ... and one of its console entry points
        namespace: /rig              # optional
        parameters: {bag: bags/demo, rate: 1.0}
        parameter_files: [params.yaml]
        remappings: {image_raw: /camera/image_raw}
        arguments: []                # extra command-line arguments before --ros-args
        restart: never               # never | on-failure | always
        max_restarts: 3
        restart_delay_s: 1.0
        on_exit: continue            # continue | shutdown: stop the graph when it ends
        shutdown_delay_s: 0.0        # with on_exit shutdown: wait, at most this long, for the others to
                                     # answer every input they took in (their counters), then stop
      - name: recorder
        command: [agg, record, -o, out, --all]   # any command instead of package/executable

Relative paths in parameter_files resolve against the graph file's folder.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import yaml
from agg_core.errors import GraphFileError

__all__ = ["Graph", "NodeSpec", "inline_parameters", "load_graph", "resolve_executable"]

_RESTART_POLICIES = ("never", "on-failure", "always")
_ON_EXIT = ("continue", "shutdown")
_NODE_KEYS = {"name", "package", "executable", "command", "namespace", "parameters", "parameter_files",
              "remappings", "arguments", "restart", "max_restarts", "restart_delay_s", "on_exit", "shutdown_delay_s", "environment"}
_GRAPH_KEYS = {"name", "environment", "nodes"}
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_NAMESPACE = re.compile(r"^/?([A-Za-z][A-Za-z0-9_]*)?(/[A-Za-z][A-Za-z0-9_]*)*$")


@dataclass
class NodeSpec:
    name: str
    command: list[str]                         # resolved argv without ROS arguments
    ros: bool                                  # a ROS node: gets --ros-args
    namespace: str = ""
    parameters: dict[str, Any] = field(default_factory=dict)
    parameter_files: list[Path] = field(default_factory=list)
    remappings: dict[str, str] = field(default_factory=dict)
    restart: str = "never"
    max_restarts: int = 3
    restart_delay_s: float = 1.0
    on_exit: str = "continue"
    shutdown_delay_s: float = 0.0
    environment: dict[str, str] = field(default_factory=dict)


@dataclass
class Graph:
    name: str
    nodes: list[NodeSpec]
    environment: dict[str, str]
    path: Path | None = None


def resolve_executable(package: str, executable: str) -> list[str]:
    """argv running a package's console entry point with this interpreter."""
    try:
        distribution = metadata.distribution(package)
    except metadata.PackageNotFoundError:
        raise GraphFileError(f"package {package!r} is not installed") from None
    scripts = {ep.name: ep for ep in distribution.entry_points if ep.group == "console_scripts"}
    if executable not in scripts:
        raise GraphFileError(f"package {package!r} has no executable {executable!r} "
                             f"(it has: {', '.join(sorted(scripts)) or 'none'})")
    return [sys.executable, "-m", "agg_tools.node_entry", package, executable]


def _expect(condition: bool, where: str, message: str) -> None:
    if not condition:
        raise GraphFileError(f"{where}: {message}")


def _string_map(value: Any, where: str) -> dict[str, str]:
    _expect(isinstance(value, dict), where, "must be a mapping")
    return {str(k): str(v) for k, v in value.items()}


def _parse_node(entry: Any, index: int, base: Path) -> NodeSpec:
    where = f"nodes[{index}]"
    _expect(isinstance(entry, dict), where, "must be a mapping")
    unknown = set(entry) - _NODE_KEYS
    _expect(not unknown, where, f"unknown key(s) {', '.join(sorted(unknown))}")
    name = entry.get("name")
    _expect(isinstance(name, str) and bool(_NAME.match(name)), where,
            f"'name' must be a valid node name, got {name!r}")
    where = f"node {name!r}"
    if "command" in entry:
        _expect("package" not in entry and "executable" not in entry, where,
                "give either 'command' or 'package' and 'executable'")
        command = entry["command"]
        _expect(isinstance(command, list) and command and all(isinstance(c, (str, int, float)) for c in command),
                where, "'command' must be a non-empty list of strings")
        command = [str(c) for c in command]
        if command[0] == "agg":
            command = [sys.executable, "-m", "agg_tools.cli.main", *command[1:]]
        ros = False
    else:
        _expect(isinstance(entry.get("package"), str) and isinstance(entry.get("executable"), str), where,
                "needs 'package' and 'executable' (or 'command')")
        command = resolve_executable(entry["package"], entry["executable"])
        ros = True
    namespace = entry.get("namespace", "") or ""
    _expect(isinstance(namespace, str) and bool(_NAMESPACE.match(namespace)), where,
            f"invalid namespace {namespace!r}")
    parameters = entry.get("parameters", {}) or {}
    _expect(isinstance(parameters, dict), where, "'parameters' must be a mapping")
    files = entry.get("parameter_files", []) or []
    _expect(isinstance(files, list), where, "'parameter_files' must be a list")
    parameter_files = [(base / f) if not Path(f).is_absolute() else Path(f) for f in map(str, files)]
    for path in parameter_files:
        _expect(path.is_file(), where, f"parameter file {path} does not exist")
    arguments = entry.get("arguments", []) or []
    _expect(isinstance(arguments, list), where, "'arguments' must be a list")
    restart = entry.get("restart", "never")
    _expect(restart in _RESTART_POLICIES, where, f"'restart' must be one of {', '.join(_RESTART_POLICIES)}")
    on_exit = entry.get("on_exit", "continue")
    _expect(on_exit in _ON_EXIT, where, f"'on_exit' must be one of {', '.join(_ON_EXIT)}")
    try:
        max_restarts = int(entry.get("max_restarts", 3))
        restart_delay_s = float(entry.get("restart_delay_s", 1.0))
        shutdown_delay_s = float(entry.get("shutdown_delay_s", 0.0))
    except (TypeError, ValueError):
        raise GraphFileError(f"{where}: 'max_restarts', 'restart_delay_s' and 'shutdown_delay_s' must be numbers") from None
    return NodeSpec(
        name=name, command=command + [str(a) for a in arguments], ros=ros, namespace=namespace,
        parameters=parameters, parameter_files=parameter_files,
        remappings=_string_map(entry.get("remappings", {}) or {}, f"{where} remappings"),
        restart=restart, max_restarts=max_restarts, restart_delay_s=restart_delay_s, on_exit=on_exit,
        shutdown_delay_s=shutdown_delay_s, environment=_string_map(entry.get("environment", {}) or {}, f"{where} environment"))


def parse_graph(document: Any, *, base: Path, source: str = "graph") -> Graph:
    _expect(isinstance(document, dict), source, "must be a mapping with a 'nodes' list")
    unknown = set(document) - _GRAPH_KEYS
    _expect(not unknown, source, f"unknown key(s) {', '.join(sorted(unknown))}")
    nodes = document.get("nodes")
    _expect(isinstance(nodes, list) and bool(nodes), source, "'nodes' must be a non-empty list")
    specs = [_parse_node(entry, i, base) for i, entry in enumerate(nodes)]
    names = [s.name for s in specs]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    _expect(not duplicates, source, f"duplicate node name(s) {', '.join(duplicates)}")
    return Graph(name=str(document.get("name", source)), nodes=specs,
                 environment=_string_map(document.get("environment", {}) or {}, f"{source} environment"))


def load_graph(path: str | Path) -> Graph:
    path = Path(path)
    if not path.is_file():
        raise GraphFileError(f"{path}: no such graph file")
    try:
        document = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise GraphFileError(f"{path}: not valid YAML{where} ({getattr(error, 'problem', error)})") from None
    graph = parse_graph(document, base=path.parent, source=str(path))
    graph.path = path
    return graph


def override_parameters(graph: Graph, assignments: list[str]) -> Graph:
    """`agg launch --set NODE.PARAMETER=VALUE`: the graph with those ROS parameters set (the
    value read as YAML: 3, 0.5, true, [a, b], text), as `ros2 launch` takes arguments. A node
    the graph lacks, or one that is not a ROS node, is a GraphFileError."""
    nodes = {spec.name: spec for spec in graph.nodes}
    for assignment in assignments:
        target, separator, text = assignment.partition("=")
        node, dot, parameter = target.partition(".")
        if not separator or not dot or not node or not parameter:
            raise GraphFileError(f"--set {assignment!r}: write NODE.PARAMETER=VALUE (e.g. photo_player.bag=bags/mine)")
        if node not in nodes:
            raise GraphFileError(f"--set {assignment!r}: the graph has no node {node!r} "
                                 f"(it has: {', '.join(nodes)})")
        if not nodes[node].ros:
            raise GraphFileError(f"--set {assignment!r}: node {node!r} is a command, not a ROS node with parameters")
        try:
            value = yaml.safe_load(text) if text.strip() else ""
        except yaml.YAMLError:
            value = text
        nodes[node].parameters = {**nodes[node].parameters, parameter: value}
    return graph


def inline_parameters(graph: Graph, executable: str) -> dict[str, Any]:
    """The inline parameters of the graph's one ROS node running `executable` (a tool that
    runs or measures what a shipped graph runs takes its settings from here)."""
    nodes = [n for n in graph.nodes if n.ros and n.command and n.command[-1].endswith(executable)]
    if len(nodes) != 1:
        raise GraphFileError(f"{graph.path or graph.name}: has {len(nodes)} {executable} nodes, need one")
    return dict(nodes[0].parameters)
