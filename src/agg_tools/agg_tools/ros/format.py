"""Messages as YAML-like text, as `ros2 topic echo` prints them.

Arrays longer than `max_array` are summarised ('<sequence type: uint8, length: 921600>'),
as `ros2 topic echo --no-arr` does, and long strings are cut at `max_string` characters.
"""

from __future__ import annotations

import array as _array
from typing import Any

import numpy as np
import yaml

__all__ = ["format_message", "select_field"]

from agg_core.errors import UsageError


def _is_message(value: Any) -> bool:
    return hasattr(value, "get_fields_and_field_types")


def _scalar(value: Any, max_string: int) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (bytes, bytearray)):
        return repr(value)
    if isinstance(value, str):
        text = value if len(value) <= max_string else value[:max_string] + "..."
        return "''" if text == "" else _quote(text)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if value != value:
            return ".nan"
        if value in (float("inf"), float("-inf")):
            return ".inf" if value > 0 else "-.inf"
        return repr(value)
    if isinstance(value, np.generic):
        return str(value.item())
    return str(value)


def _quote(text: str) -> str:
    # YAML's own quoting rules, as ros2 topic echo (which dumps with PyYAML) applies them
    dumped = yaml.safe_dump(text, default_flow_style=True, width=float("inf"), allow_unicode=True)
    return dumped.removesuffix("\n").removesuffix("\n...").rstrip("\n")


def _element_type(field_type: str) -> str:
    base = field_type
    for prefix in ("sequence<", ):
        if base.startswith(prefix):
            base = base[len(prefix):].rstrip(">").split(",")[0]
    return base.split("[")[0]


def _lines(value: Any, field_type: str, indent: int, max_array: int, max_string: int) -> list[str]:
    pad = "  " * indent
    out: list[str] = []
    if _is_message(value):
        for name, sub_type in value.get_fields_and_field_types().items():
            sub = getattr(value, name)
            if _is_message(sub):
                nested = _lines(sub, sub_type, indent + 1, max_array, max_string)
                out.append(f"{pad}{name}:" if nested else f"{pad}{name}: {{}}")
                out.extend(nested)
            elif isinstance(sub, (list, tuple, _array.array, np.ndarray)):
                out.extend(_sequence(name, sub, sub_type, indent, max_array, max_string))
            else:
                out.append(f"{pad}{name}: {_scalar(sub, max_string)}")
        return out
    return [f"{pad}{_scalar(value, max_string)}"]


def _sequence(name: str, values: Any, field_type: str, indent: int, max_array: int, max_string: int) -> list[str]:
    pad = "  " * indent
    length = len(values)
    if length == 0:
        return [f"{pad}{name}: []"]
    if length > max_array:
        return [f"{pad}{name}: '<sequence type: {_element_type(field_type)}, length: {length}>'"]
    out = [f"{pad}{name}:"]
    for item in values:
        if _is_message(item):
            sub = _lines(item, "", indent + 1, max_array, max_string)
            if not sub:  # a message with constants only
                out.append(f"{pad}- {{}}")
                continue
            first = sub[0].lstrip()
            out.append(f"{pad}- {first}")
            out.extend(sub[1:])  # already indented to the column after "- "
        else:
            out.append(f"{pad}- {_scalar(item, max_string)}")
    return out


def format_message(message: Any, *, max_array: int = 16, max_string: int = 128) -> str:
    """Text of one message (or field value), without the '---' separator."""
    if _is_message(message):
        return "\n".join(_lines(message, "", 0, max_array, max_string))
    if isinstance(message, (list, tuple, _array.array, np.ndarray)):
        lines = _sequence("value", message, "", 0, max_array, max_string)
        return "\n".join(lines)
    return _scalar(message, max_string)


def select_field(message: Any, path: str) -> Any:
    """message.a.b for path 'a.b'; UsageError naming the missing part."""
    value = message
    for part in [p for p in path.split(".") if p]:
        if not _is_message(value) or part not in value.get_fields_and_field_types():
            available = ", ".join(value.get_fields_and_field_types()) if _is_message(value) else "none"
            raise UsageError(f"no field {part!r} in {path!r} (fields here: {available})")
        value = getattr(value, part)
    return value
