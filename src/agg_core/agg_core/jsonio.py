"""JSON for ground truth and dataset indexes: numpy arrays and scalars written as lists and
numbers, one implementation for every writer."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["dump_json", "dumps_json", "to_jsonable"]


def to_jsonable(value: Any) -> Any:
    """json.dumps `default=` hook: ndarray -> list, numpy scalar -> Python number."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def dumps_json(document: Any, *, indent: int | None = None) -> str:
    return json.dumps(document, indent=indent, default=to_jsonable)


def dump_json(path: str | Path, document: Any) -> None:
    Path(path).write_text(dumps_json(document, indent=1))
