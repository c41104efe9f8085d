"""What a node offers, read from the node itself: its topics with their types and QoS, its
services and its parameters with their descriptors and defaults. `agg docs` writes the node
pages of docs/nodes from it, so a page cannot say anything the node does not declare."""

from __future__ import annotations

import contextlib
import importlib
import inspect
from collections.abc import Iterator
from dataclasses import dataclass, field
from importlib import metadata

import rclpy
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node

__all__ = ["NodeInterface", "Endpoint", "ParameterInfo", "describe_node", "node_entry_points", "started_node"]

#: Topics and services every rclpy node has; they are not the node's own interface.
_STANDARD_TOPICS = {"/parameter_events", "/rosout"}
_STANDARD_SERVICE_SUFFIXES = ("/describe_parameters", "/get_parameters", "/get_parameter_types",
                              "/list_parameters", "/set_parameters", "/set_parameters_atomically",
                              "/get_type_description")
_STANDARD_PARAMETERS = {"use_sim_time", "start_type_description_service"}
_TYPE_NAMES = {ParameterType.PARAMETER_BOOL: "bool", ParameterType.PARAMETER_INTEGER: "int",
               ParameterType.PARAMETER_DOUBLE: "float", ParameterType.PARAMETER_STRING: "string",
               ParameterType.PARAMETER_BOOL_ARRAY: "bool[]", ParameterType.PARAMETER_INTEGER_ARRAY: "int[]",
               ParameterType.PARAMETER_DOUBLE_ARRAY: "float[]", ParameterType.PARAMETER_STRING_ARRAY: "string[]",
               ParameterType.PARAMETER_BYTE_ARRAY: "byte[]"}


@dataclass(frozen=True)
class Endpoint:
    name: str
    type: str           # package/msg/Name or package/srv/Name
    qos: str = ""       # e.g. "reliable, volatile, keep last 10"


@dataclass(frozen=True)
class ParameterInfo:
    name: str
    type: str
    default: object
    description: str
    read_only: bool = False


@dataclass
class NodeInterface:
    name: str
    package: str
    executable: str
    module: str
    publishers: list[Endpoint] = field(default_factory=list)
    subscriptions: list[Endpoint] = field(default_factory=list)
    services: list[Endpoint] = field(default_factory=list)
    parameters: list[ParameterInfo] = field(default_factory=list)


def node_entry_points() -> list[metadata.EntryPoint]:
    """The project's node executables: console scripts of agg_* packages in a `ros` module."""
    return sorted((entry for entry in metadata.entry_points(group="console_scripts")
                   if entry.value.startswith("agg_") and ".ros." in entry.value), key=lambda e: e.name)


def _type_name(cls) -> str:
    # rosidl classes live in <package>.msg._<module> / <package>.srv._<module>
    package, kind = cls.__module__.split(".")[:2]
    return f"{package}/{kind}/{cls.__name__}"


def _qos_text(profile) -> str:
    history = (f"keep last {profile.depth}" if profile.history.name == "KEEP_LAST" else profile.history.name.lower())
    return f"{profile.reliability.name.lower().replace('_', ' ')}, {profile.durability.name.lower()}, {history}"


def _node_class(module_name: str) -> type[Node]:
    module = importlib.import_module(module_name)
    classes = [cls for _, cls in inspect.getmembers(module, inspect.isclass)
               if issubclass(cls, Node) and cls.__module__ == module.__name__]
    if len(classes) != 1:
        raise LookupError(f"{module_name}: expected one Node subclass, found {len(classes)}")
    return classes[0]


@contextlib.contextmanager
def started_node(entry: metadata.EntryPoint, required: dict[str, object] | None = None) -> Iterator[Node]:
    """The node of `entry` started in this process with its defaults (and `required`: values
    for parameters it cannot start without), destroyed on leaving."""
    module_name = entry.value.split(":")[0]
    arguments = ["--ros-args"]
    for name, value in (required or {}).items():
        arguments += ["-p", f"{name}:={str(value).lower() if isinstance(value, bool) else value}"]
    rclpy.init(args=arguments)
    try:
        node = _node_class(module_name)()
        try:
            yield node
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()


def describe_node(entry: metadata.EntryPoint, required: dict[str, object] | None = None) -> NodeInterface:
    """Start the node of `entry` in this process with its defaults (and `required`, shown as
    required), read what it declared, destroy it."""
    with started_node(entry, required) as node:
        return _read_interface(node, entry, entry.value.split(":")[0], set(required or {}))


def _read_interface(node: Node, entry, module_name: str, required: set[str]) -> NodeInterface:
    interface = NodeInterface(name=node.get_name(), package=module_name.split(".")[0], executable=entry.name,
                              module=module_name)
    for publisher in node.publishers:
        if publisher.topic_name not in _STANDARD_TOPICS:
            interface.publishers.append(Endpoint(publisher.topic_name, _type_name(publisher.msg_type),
                                                 _qos_text(publisher.qos_profile)))
    adaptive = {id(s.subscription): s.mode for s in getattr(node, "sensor_subscriptions", [])}
    for subscription in node.subscriptions:
        qos = _qos_text(subscription.qos_profile)
        if adaptive.get(id(subscription)) == "auto":
            qos += " (sensor_qos auto: best effort as soon as a publisher offers only that)"
        interface.subscriptions.append(Endpoint(subscription.topic_name, _type_name(subscription.msg_type), qos))
    for service in node.services:
        if not service.srv_name.endswith(_STANDARD_SERVICE_SUFFIXES):
            interface.services.append(Endpoint(service.srv_name, _type_name(service.srv_type)))
    names = sorted(set(node._parameters) - _STANDARD_PARAMETERS)
    for descriptor in node.describe_parameters(names):
        # an empty array parameter is declared by type only: rclpy holds it uninitialised
        value = node.get_parameter_or(descriptor.name, None).value
        kind = _TYPE_NAMES.get(descriptor.type, "?")
        if value is None:
            value = [] if kind.endswith("[]") else None             # None: declared without a value (unset)
        default = "(required)" if descriptor.name in required else value
        interface.parameters.append(ParameterInfo(descriptor.name, kind, default, descriptor.description,
                                                  descriptor.read_only))
    for endpoints in (interface.publishers, interface.subscriptions, interface.services):
        endpoints.sort(key=lambda e: e.name)
    return interface
