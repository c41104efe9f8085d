"""Node parameters from a frozen dataclass: declared once with descriptions, read back typed.

Every parameter is declared read-only: a node reads its parameters once, at start, into
the configs of its core, so a change at run time would not apply; `ros2 param set` is then
refused by rclpy ("parameter ... cannot be set because it is read-only") instead of
answering success while the node keeps the old value. Set them at start (a params file,
`ros2 run ... --ros-args -p`, `agg launch --set`)."""

from __future__ import annotations

import dataclasses
from typing import TypeVar

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = ["declare_dataclass_parameters"]

T = TypeVar("T")

_ARRAY_TYPES = {str: ParameterType.PARAMETER_STRING_ARRAY, float: ParameterType.PARAMETER_DOUBLE_ARRAY,
                int: ParameterType.PARAMETER_INTEGER_ARRAY, bool: ParameterType.PARAMETER_BOOL_ARRAY}


_ARRAY_PARAMETER_TYPES = {str: Parameter.Type.STRING_ARRAY, float: Parameter.Type.DOUBLE_ARRAY,
                          int: Parameter.Type.INTEGER_ARRAY, bool: Parameter.Type.BOOL_ARRAY}
_SCALAR_TYPES = {str: (ParameterType.PARAMETER_STRING, Parameter.Type.STRING),
                 float: (ParameterType.PARAMETER_DOUBLE, Parameter.Type.DOUBLE),
                 int: (ParameterType.PARAMETER_INTEGER, Parameter.Type.INTEGER),
                 bool: (ParameterType.PARAMETER_BOOL, Parameter.Type.BOOL)}


def declare_dataclass_parameters(node: Node, cls: type[T], descriptions: dict[str, str]) -> T:
    """Declare one parameter per field of `cls` (defaults from the dataclass) and return an
    instance holding the values the node was started with. Tuple fields are arrays; their
    element type comes from the annotation `tuple[X, ...]`. A field `X | None = None` is a
    parameter of type X declared without a value: unset, it reads back as None (the core's
    "the model's / the weights' own setting"), so no sentinel value stands for "unset"."""
    values = {}
    for field in dataclasses.fields(cls):
        default = field.default if field.default is not dataclasses.MISSING else field.default_factory()
        descriptor = ParameterDescriptor(description=descriptions.get(field.name, ""), read_only=True)
        if isinstance(default, tuple):
            element = _tuple_element_type(field.type)
            descriptor.type = _ARRAY_TYPES[element]
            # an empty list would be typed BYTE_ARRAY by rclpy: declare the type instead
            initial = list(default) if default else _ARRAY_PARAMETER_TYPES[element]
            node.declare_parameter(field.name, initial, descriptor)
            parameter = node.get_parameter_or(field.name, Parameter(field.name, value=list(default)))
            values[field.name] = tuple(parameter.value or ())
        elif default is None:
            descriptor.type, declared = _SCALAR_TYPES[_optional_element_type(field.type)]
            node.declare_parameter(field.name, declared, descriptor)
            values[field.name] = node.get_parameter_or(field.name, Parameter(field.name)).value
        else:
            node.declare_parameter(field.name, default, descriptor)
            values[field.name] = node.get_parameter(field.name).value
    return cls(**values)


def _optional_element_type(annotation) -> type:
    """X of an annotation `X | None` (or Optional[X]); a field defaulting to None must say it."""
    text = str(annotation).replace(" ", "").replace("typing.", "")
    for name, kind in (("str", str), ("float", float), ("int", int), ("bool", bool)):
        if text in (f"{name}|None", f"None|{name}", f"Optional[{name}]") or text.startswith(f"<class'{name}'>|"):
            return kind
    raise TypeError(f"a parameter defaulting to None needs an annotation X | None with X str, float, int or bool, "
                    f"got {annotation!r}")


def _tuple_element_type(annotation) -> type:
    text = str(annotation)
    for name, kind in (("str", str), ("float", float), ("int", int), ("bool", bool)):
        if f"[{name}," in text.replace(" ", "") or f"[{name}]" in text.replace(" ", ""):
            return kind
    return str
