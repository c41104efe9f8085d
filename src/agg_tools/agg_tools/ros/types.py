"""Message classes by type name, including types known only from a bag's schemas."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from functools import cache

from agg_core.errors import TypeDefinitionError

from agg_tools.bag.msgdefs import normalise_type_name, split_message_definition
from agg_tools.interfaces import InterfaceCache

__all__ = ["message_class", "try_message_class"]

_activated_prefixes: set = set()


def _import(full_name: str) -> type | None:
    package, kind, name = full_name.split("/")
    try:
        module = importlib.import_module(f"{package}.{kind}")
    except ImportError:
        return None
    return getattr(module, name, None)


@cache
def _installed(full_name: str) -> type | None:
    return _import(full_name)


def _package_installed(package: str) -> bool:
    try:
        importlib.import_module(package)
    except ImportError:
        return False
    return True


def _activate_new_cache_prefixes() -> bool:
    """Activate generated interface prefixes that appeared since the last look (another
    process, e.g. `agg play`, may have built them); True if there were any."""
    cache = InterfaceCache()
    fresh = [p for p in cache.prefixes() if p not in _activated_prefixes]
    for prefix in fresh:
        cache.activate(prefix)
        _activated_prefixes.add(prefix)
    if fresh:
        importlib.invalidate_caches()
        _installed.cache_clear()
    return bool(fresh)


def try_message_class(type_name: str) -> type | None:
    """The class of an installed (or already generated) type, or None."""
    full = normalise_type_name(type_name)
    found = _installed(full)
    if found is None and _activate_new_cache_prefixes():
        found = _installed(full)
    return found


def message_class(type_name: str, definition: str = "", log: Callable[[str], None] | None = None) -> type:
    """Class for `type_name` ('pkg/msg/Type').

    Installed types are imported. Otherwise, when `definition` (a concatenated ros2msg
    schema, as stored in MCAP) is given, the missing packages are generated with rosidl
    into the interface cache and imported from there; `log` hears when such a build runs.

    Raises:
        TypeDefinitionError: not installed and no definition to build it from.
    """
    full = normalise_type_name(type_name)
    found = try_message_class(full)
    if found is not None:
        return found
    if not definition.strip():
        raise TypeDefinitionError(f"type {full} has no definition: it is not installed and no schema "
                                  "for it was given")
    definitions = split_message_definition(full, definition)
    missing = {}
    for name, text in definitions.items():
        if try_message_class(name) is not None:
            continue
        package = name.split("/")[0]
        if _package_installed(package):
            raise TypeDefinitionError(f"type {name} is not in the installed package {package}; "
                                      "rebuild that package with the type or uninstall it")
        missing[name] = text
    prefix = InterfaceCache().build(missing, log=log)
    importlib.invalidate_caches()
    _installed.cache_clear()
    found = _import(full)
    if found is None:
        raise TypeDefinitionError(f"type {full} was generated under {prefix} but does not import")
    return found


def decoded_messages(path, topics=None, *, type_name: str | None = None):
    """(topic, log time ns, message) for each message of a bag, in log-time order, decoded
    with rclpy's deserializer; types resolved as the player does (generated from the bag's
    schemas when not installed). `type_name` keeps the topics of that type only."""
    from rclpy.serialization import deserialize_message

    from agg_tools.bag import BagReader

    reader = BagReader(path)
    chosen = {name: info for name, info in reader.topics.items()
              if (topics is None or name in topics) and (type_name is None or info.type == type_name)}
    decoders = {}
    for name, info in chosen.items():
        decoders[name] = _recorded_decoder(info) or (
            lambda data, cls=message_class(info.type, info.message_definition): deserialize_message(data, cls))
    if not decoders:
        return
    for message in reader.messages(topics=list(decoders)):
        yield message.topic, message.log_time_ns, decoders[message.topic](message.data)


def _fields_of(definition: str) -> dict[str, tuple[str, ...]]:
    """Each type of a concatenated definition as its field and constant lines, comments and
    layout left out: two recorders' texts of one definition compare equal."""
    import re

    sections = {}
    for index, part in enumerate(re.split(r"^=+\s*$", definition, flags=re.MULTILINE)):
        lines = part.strip().splitlines()
        name = "root"
        if index and lines and lines[0].startswith("MSG:"):
            name, lines = lines[0][4:].strip(), lines[1:]
        body = (re.sub(r"\s+", " ", line.split("#", 1)[0]).strip() for line in lines)
        sections[name] = tuple(line for line in body if line)
    return sections


def _recorded_decoder(info):
    """A decoder of the bag's own definition where it differs from the installed type's (a
    results bag recorded before agg_msgs gained a field): mcap_ros2's dynamic decoder, whose
    messages have the same attribute names. None where the installed type matches."""
    from agg_tools.bag.msgdefs import message_definition

    if not info.message_definition.strip() or try_message_class(normalise_type_name(info.type)) is None:
        return None
    try:
        installed = message_definition(info.type)
    except Exception:  # noqa: BLE001 - no installed definition text: rclpy's type decides
        return None
    if _fields_of(installed) == _fields_of(info.message_definition):
        return None
    from mcap_ros2._dynamic import generate_dynamic

    decode = generate_dynamic(normalise_type_name(info.type), info.message_definition)
    return decode[normalise_type_name(info.type)]
