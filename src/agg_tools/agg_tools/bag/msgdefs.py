"""Message definitions in rosbag2's concatenated ros2msg form, for MCAP schemas.

A recorded schema holds the type's .msg text followed by each type it depends on:

    <text of pkg/msg/Type>
    ================================================================================
    MSG: std_msgs/Header
    <text of std_msgs/msg/Header>

The .msg files come from the share/ folders of the installed interface packages (the
venv prefix, AMENT_PREFIX_PATH) and of interface packages generated from bag schemas.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Iterable
from pathlib import Path

from agg_core.errors import TypeDefinitionError

__all__ = [
    "BUILTIN_TYPES",
    "SEPARATOR",
    "field_types",
    "find_interface_file",
    "interface_search_prefixes",
    "message_definition",
    "normalise_type_name",
    "split_message_definition",
]

SEPARATOR = "=" * 80
BUILTIN_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring", "time", "duration",
})
_extra_prefixes: list[Path] = []


def add_interface_prefix(prefix: Path) -> None:
    """Make the interfaces installed under `prefix` (share/<pkg>/msg) findable."""
    if prefix not in _extra_prefixes:
        _extra_prefixes.append(prefix)


def interface_search_prefixes() -> list[Path]:
    prefixes = list(_extra_prefixes)
    for entry in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if entry:
            prefixes.append(Path(entry))
    prefixes.append(Path(sys.prefix))
    seen, unique = set(), []
    for prefix in prefixes:
        if prefix not in seen:
            seen.add(prefix)
            unique.append(prefix)
    return unique


def normalise_type_name(type_name: str, *, context_package: str | None = None) -> str:
    """'pkg/Type', 'pkg/msg/Type' or (inside pkg) 'Type' -> 'pkg/msg/Type'."""
    parts = type_name.strip().split("/")
    if len(parts) == 3:
        return type_name.strip()
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 1 and context_package:
        return f"{context_package}/msg/{parts[0]}"
    raise TypeDefinitionError(f"cannot resolve message type name {type_name!r}")


def find_interface_file(type_name: str) -> Path:
    package, kind, name = normalise_type_name(type_name).split("/")
    for prefix in interface_search_prefixes():
        candidate = prefix / "share" / package / kind / f"{name}.{kind}"
        if candidate.is_file():
            return candidate
    raise TypeDefinitionError(f"no definition of {type_name} found (searched share/{package}/{kind}/ "
                              f"under {', '.join(str(p) for p in interface_search_prefixes())})")


_ARRAY_SUFFIX = re.compile(r"\[[^\]]*\]$")
_BOUNDED_STRING = re.compile(r"^(w?string)<=\d+$")


def field_types(msg_text: str, package: str) -> list[str]:
    """Full names ('pkg/msg/Type') of the non-builtin types the fields of a .msg refer to."""
    found: list[str] = []
    for raw_line in msg_text.splitlines():
        line = raw_line.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2:
            continue
        type_token, name_token = tokens[0], tokens[1]
        if "=" in name_token or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue  # constant: 'int32 FOO=1' or 'int32 FOO = 1'
        base = _ARRAY_SUFFIX.sub("", type_token)
        base = _BOUNDED_STRING.sub(r"\1", base)
        if base in BUILTIN_TYPES:
            continue
        if base == "Header":
            base = "std_msgs/Header"
        full = normalise_type_name(base, context_package=package)
        if full not in found:
            found.append(full)
    return found


def message_definition(type_name: str) -> str:
    """The concatenated ros2msg definition of a type and all types it depends on."""
    root = normalise_type_name(type_name)
    root_text = find_interface_file(root).read_text()
    parts = [root_text.rstrip("\n")]
    seen = {root}
    queue = field_types(root_text, root.split("/")[0])
    while queue:
        dependency = queue.pop(0)
        if dependency in seen:
            continue
        seen.add(dependency)
        text = find_interface_file(dependency).read_text()
        package, _, name = dependency.split("/")
        parts.append(f"{SEPARATOR}\nMSG: {package}/{name}\n{text.rstrip(chr(10))}")
        queue.extend(field_types(text, package))
    return "\n".join(parts) + "\n"


def split_message_definition(root_type: str, text: str) -> dict[str, str]:
    """Inverse of message_definition: 'pkg/msg/Type' -> .msg text, root type first."""
    root = normalise_type_name(root_type)
    definitions: dict[str, str] = {}
    current, lines = root, []

    def flush() -> None:
        definitions.setdefault(current, "\n".join(lines).strip("\n") + "\n")

    for line in text.splitlines():
        if line.strip() and set(line.strip()) == {"="} and len(line.strip()) >= 10:
            flush()
            current, lines = None, []
            continue
        if current is None:
            if line.startswith("MSG:"):
                current = normalise_type_name(line[4:].strip())
            elif line.strip():
                raise TypeDefinitionError(f"schema of {root_type}: expected 'MSG: pkg/Type' after a separator, got {line!r}")
            continue
        lines.append(line)
    if current is not None:
        flush()
    return definitions


def required_types(definitions: dict[str, str]) -> Iterable[str]:
    """All non-builtin types the given definitions refer to."""
    for type_name, text in definitions.items():
        yield from field_types(text, type_name.split("/")[0])
