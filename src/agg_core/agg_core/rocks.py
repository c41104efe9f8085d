"""The per-rock table a QA/QC engineer signs: one row per measured rock from any graph
(stockpile photos, conveyor three-view, LiDAR or UAV stockpile completion), in SI, with where
its scale came from, the filters of its gradation and whether it counts in it (and why not).
Rows to CSV and JSON, in SI or US customary units (inches, pounds, US short tons, cubic feet).

Pure: rows are made from messages in agg_ros.agg_convert; written by `agg export`.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict, dataclass, field, fields

from agg_core.units import CUBIC_FOOT_M3, INCH_M, POUND_KG

__all__ = ["ROCK_FIELDS", "UNIT_SYSTEMS", "RockRow", "rows_to_csv", "rows_to_json", "to_units"]

UNIT_SYSTEMS = ("si", "us")
SQUARE_INCH_M2 = INCH_M**2


@dataclass
class RockRow:
    source: str                       # the topic the rock came from
    kind: str                         # "photo" (2D), "three_view" (conveyor), "completed" (3D stockpile)
    stamp_ns: int
    frame_id: str
    sample_id: str
    rock_id: int
    scale_source: str                 # how lengths were made metric: ball, parameter, camera_distance, markers, ...
    counted: bool                     # counts in the run's gradation
    why_not: str                      # empty when counted
    filters: str                      # the gradation's filters, e.g. "touches_border=false"
    equivalent_diameter_m: float = math.nan     # 2D: of the silhouette; 3D: of the volume
    longest_dimension_m: float = math.nan       # 2D: L max; 3D: c
    intermediate_dimension_m: float = math.nan  # 2D: L min (the silhouette's width); 3D: b
    shortest_dimension_m: float = math.nan      # 3D: a
    flat_elongated_ratio: float = math.nan
    circularity: float = math.nan               # 2D
    sphericity: float = math.nan                # 3D
    area_m2: float = math.nan                   # 2D silhouette
    volume_m3: float = math.nan
    mass_kg: float = math.nan
    shape_percentage: float = math.nan          # 3D: visible fraction
    score: float = math.nan                     # the segmenter's confidence
    extra: dict = field(default_factory=dict)


ROCK_FIELDS = [f.name for f in fields(RockRow) if f.name != "extra"]
_LENGTHS = ("equivalent_diameter_m", "longest_dimension_m", "intermediate_dimension_m", "shortest_dimension_m")


def to_units(row: RockRow, units: str) -> dict:
    """A row as a flat dict, quantities renamed with their unit: SI as stored (…_m, …_kg), or
    US customary (…_in, …_lb, …_ft3, …_in2)."""
    if units not in UNIT_SYSTEMS:
        raise ValueError(f"units {units!r}: one of {', '.join(UNIT_SYSTEMS)}")
    values = asdict(row)
    values.pop("extra")
    if units == "si":
        return values
    out = {}
    for name, value in values.items():
        if name in _LENGTHS:
            out[name[:-2] + "_in"] = value / INCH_M
        elif name == "mass_kg":
            out["mass_lb"] = value / POUND_KG
        elif name == "volume_m3":
            out["volume_ft3"] = value / CUBIC_FOOT_M3
        elif name == "area_m2":
            out["area_in2"] = value / SQUARE_INCH_M2
        else:
            out[name] = value
    return out


def rows_to_csv(rows: list[RockRow], units: str = "si") -> str:
    """CSV with a header row naming each column with its unit; NaN as an empty cell."""
    converted = [to_units(r, units) for r in rows]
    header = list(to_units(RockRow("", "", 0, "", "", 0, "", False, "", ""), units))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=header, lineterminator="\n")
    writer.writeheader()
    for row in converted:
        writer.writerow({k: ("" if isinstance(v, float) and not math.isfinite(v) else
                             (f"{v:.6g}" if isinstance(v, float) else v)) for k, v in row.items()})
    return buffer.getvalue()


def rows_to_json(rows: list[RockRow], units: str = "si", **about) -> str:
    """JSON: {"units": ..., <about>, "rocks": [...]}, NaN as null."""
    def clean(value):
        return None if isinstance(value, float) and not math.isfinite(value) else value

    rocks = [{k: clean(v) for k, v in to_units(r, units).items()} for r in rows]
    return json.dumps({"units": units, **about, "rocks": rocks}, indent=1)
