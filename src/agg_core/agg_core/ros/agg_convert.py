"""Conversions between agg_core's measurement types and agg_msgs, in one place."""

from __future__ import annotations

from dataclasses import fields

from agg_core.morphology2d import Morphology2D
from agg_core.morphology3d import Morphology3D
from agg_msgs.msg import Morphology2D as Morphology2DMsg
from agg_msgs.msg import Morphology3D as Morphology3DMsg

__all__ = ["morphology2d_to_msg", "morphology3d_to_msg"]


def _fill(message, value) -> object:
    """Copy the dataclass's fields the message also has (both use the same SI names); a
    missing value leaves every float NaN."""
    slots = message.get_fields_and_field_types()
    for name, kind in slots.items():
        if kind == "double":
            setattr(message, name, float("nan"))
    if value is not None:
        for item in fields(value):
            if item.name in slots:
                setattr(message, item.name, float(getattr(value, item.name)))
    return message


def morphology2d_to_msg(morphology: Morphology2D | None) -> Morphology2DMsg:
    return _fill(Morphology2DMsg(), morphology)


def morphology3d_to_msg(morphology: Morphology3D | None) -> Morphology3DMsg:
    return _fill(Morphology3DMsg(), morphology)
