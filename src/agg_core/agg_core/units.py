"""Unit conversions. Messages and APIs are SI; inches and pounds appear only in reports."""

from __future__ import annotations

__all__ = ["CUBIC_FOOT_M3", "CUBIC_YARD_M3", "INCH_M", "POUND_KG", "SQUARE_FOOT_M2", "US_SHORT_TON_KG", "WATER_DENSITY_KG_M3",
           "inches_to_metres", "kg_to_pounds", "metres_to_inches", "pounds_to_kg"]

INCH_M = 0.0254
POUND_KG = 0.45359237
SQUARE_FOOT_M2 = (12 * INCH_M) ** 2
CUBIC_FOOT_M3 = (12 * INCH_M) ** 3
CUBIC_YARD_M3 = 27 * CUBIC_FOOT_M3
US_SHORT_TON_KG = 2000 * POUND_KG
WATER_DENSITY_KG_M3 = 1000.0          # density = specific gravity Gs * this


def metres_to_inches(value_m: float) -> float:
    return value_m / INCH_M


def inches_to_metres(value_in: float) -> float:
    return value_in * INCH_M


def kg_to_pounds(value_kg: float) -> float:
    return value_kg / POUND_KG


def pounds_to_kg(value_lb: float) -> float:
    return value_lb * POUND_KG
