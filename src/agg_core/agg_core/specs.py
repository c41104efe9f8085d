"""Gradation specifications and the verdict on a sample: bands of a size measure at control
points (percent passing by count or mass), from the data files in agg_core/data/specs or a
user's YAML, checked against the measured rocks with a bootstrap confidence interval per
control point, so an inspector sees when a sample is too small to decide.

A spec file:

    standard: FHWA FP-14 Table 705-1, intermediate dimension   # what it is
    basis: count                # the percent is of the rocks by count, or by mass
    measure: intermediate_dimension   # intermediate_dimension | longest_dimension |
                                      # shortest_dimension | equivalent_diameter | mass
    unit: in                    # of the limits: in, mm, m (lengths); lb, kg (mass)
    classes:
      FP14-1: [[15, 3, 6], [50, 5, 8], [85, 7, 11], [100, 9, 15]]   # [percent, min, max] ...

Refused, with the file and line: missing keys or units, percents outside (0, 100] or
repeated, min above max, limits that fall as the percent rises, and two classes whose bands
overlap at every control point (they could not be told apart).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from agg_core.errors import UsageError
from agg_core.gradation import d_values
from agg_core.units import INCH_M, POUND_KG

__all__ = ["MEASURES", "ControlPoint", "PointVerdict", "Spec", "SpecVerdict", "builtin_spec_files", "evaluate_spec",
           "find_spec", "load_spec_file"]

#: spec measure -> the rock row field (agg_core.rocks.RockRow) it reads, in SI
MEASURES = {"intermediate_dimension": "intermediate_dimension_m", "longest_dimension": "longest_dimension_m",
            "shortest_dimension": "shortest_dimension_m", "equivalent_diameter": "equivalent_diameter_m",
            "mass": "mass_kg"}
#: unit -> (kind, SI per unit)
UNITS = {"in": ("length", INCH_M), "mm": ("length", 1e-3), "m": ("length", 1.0), "lb": ("mass", POUND_KG),
         "kg": ("mass", 1.0)}
SPEC_DIR = Path(__file__).parent / "data" / "specs"
#: a control point beyond the sample's own curve (D100 above its largest rock's plotting position,
#: or a low percent below its smallest) reads an extreme rock: a sample of fewer rocks than a
#: Wolman count's 100 may simply not hold the rocks of that tail, so a limit the missing tail
#: could meet is undecided, not failed
MIN_ROCKS_FOR_EXTREMES = 100


@dataclass(frozen=True)
class ControlPoint:
    percent: float
    low_si: float
    high_si: float


@dataclass(frozen=True)
class Spec:
    name: str                       # the class, e.g. FP14-3
    standard: str
    basis: str                      # count | mass
    measure: str
    unit: str                       # the file's unit (for display)
    points: tuple[ControlPoint, ...]
    source: str = ""                # the file

    def to_unit(self, value_si: float) -> float:
        return value_si / UNITS[self.unit][1]


@dataclass
class PointVerdict:
    point: ControlPoint
    value_si: float                 # D at the point's percent, on the rocks' own curve
    low_ci_si: float                # 95% bootstrap interval over the rocks
    high_ci_si: float
    status: str                     # pass | fail | undecided


@dataclass
class SpecVerdict:
    spec: Spec
    sample_size: int
    points: list[PointVerdict] = field(default_factory=list)

    @property
    def status(self) -> str:
        if not self.points or self.sample_size == 0:
            return "undecided"
        statuses = {p.status for p in self.points}
        return "fail" if "fail" in statuses else "pass" if statuses == {"pass"} else "undecided"

    def distance(self) -> float:
        """How far the sample's curve lies outside the band: the sum over the control points of
        |log(D / nearest limit)| (0 inside the band); the best-matching class has the least."""
        total = 0.0
        for p in self.points:
            if not np.isfinite(p.value_si) or p.value_si <= 0:
                return float("inf")
            nearest = min(max(p.value_si, p.point.low_si), p.point.high_si)
            total += abs(np.log(p.value_si / nearest))
        return total


def _line(node) -> int:
    return node.start_mark.line + 1


def load_spec_file(path: str | Path) -> list[Spec]:
    """Every class of a spec file, validated; a UsageError names the file, the line and why."""
    path = Path(path)
    try:
        text = path.read_text()
        root = yaml.compose(text)
        document = yaml.safe_load(text)
    except (OSError, yaml.YAMLError) as error:
        raise UsageError(f"{path}: not a readable YAML file ({error})") from None

    def fail(line: int, message: str):
        raise UsageError(f"{path}:{line}: {message}")

    if not isinstance(document, dict) or root is None:
        fail(1, "a spec file is a mapping with standard, basis, measure, unit and classes")
    keys = {key.value: (key, value) for key, value in root.value}
    for name in ("standard", "basis", "measure", "unit", "classes"):
        if name not in document:
            fail(1, f"missing {name!r}")
    if document["basis"] not in ("count", "mass"):
        fail(_line(keys["basis"][1]), f"basis {document['basis']!r}: count or mass")
    measure, unit = document["measure"], document["unit"]
    if measure not in MEASURES:
        fail(_line(keys["measure"][1]), f"measure {measure!r}: one of {', '.join(MEASURES)}")
    if unit not in UNITS:
        fail(_line(keys["unit"][1]), f"unit {unit!r}: one of {', '.join(UNITS)}")
    if (UNITS[unit][0] == "mass") != (measure == "mass"):
        fail(_line(keys["unit"][1]), f"unit {unit!r} does not measure {measure!r}")
    classes_node = keys["classes"][1]
    if not isinstance(document["classes"], dict) or not document["classes"]:
        fail(_line(classes_node), "classes: a mapping of class name to [[percent, min, max], ...]")
    factor = UNITS[unit][1]
    specs = []
    # the mapping's nodes give each class its line; the loaded mapping its values, in the same order
    for (key_node, _), (key, rows) in zip(classes_node.value, document["classes"].items()):
        name, line = str(key), _line(key_node)
        if not isinstance(rows, list) or not rows or not all(isinstance(r, list) and len(r) == 3 for r in rows):
            fail(line, f"class {name}: a list of [percent, min, max]")
        try:
            rows = sorted((float(p), float(lo), float(hi)) for p, lo, hi in rows)
        except (TypeError, ValueError):
            fail(line, f"class {name}: percent, min and max must be numbers")
        percents = [r[0] for r in rows]
        if any(not 0 < p <= 100 for p in percents) or len(set(percents)) != len(percents):
            fail(line, f"class {name}: percents must lie in (0, 100] and appear once, got {percents}")
        for percent, low, high in rows:
            if not 0 <= low <= high:
                fail(line, f"class {name}: at {percent:g}% min {low:g} is above max {high:g} (or negative)")
        for (p0, lo0, hi0), (p1, lo1, hi1) in zip(rows, rows[1:]):
            if lo1 < lo0 or hi1 < hi0:
                fail(line, f"class {name}: limits fall from {p0:g}% to {p1:g}% ({lo0:g}-{hi0:g} {unit} to "
                           f"{lo1:g}-{hi1:g} {unit}): a percent-passing curve never falls")
        points = tuple(ControlPoint(p, lo * factor, hi * factor) for p, lo, hi in rows)
        specs.append((line, Spec(name, str(document["standard"]), document["basis"], measure, unit, points, str(path))))
    for index, (line, spec) in enumerate(specs):
        for _, other in specs[:index]:
            common = {p.percent: p for p in other.points}
            shared = [(p, common[p.percent]) for p in spec.points if p.percent in common]
            if shared and all(min(a.high_si, b.high_si) - max(a.low_si, b.low_si) > 0 for a, b in shared):
                fail(line, f"classes {other.name} and {spec.name} overlap at every control point: no sample "
                           "could tell them apart")
    names = [spec.name for _, spec in specs]
    if len(set(names)) != len(names):
        fail(_line(classes_node), "a class name appears twice")
    return [spec for _, spec in specs]


def builtin_spec_files() -> list[Path]:
    return sorted(SPEC_DIR.glob("*.yaml"))


def find_spec(name_or_file: str) -> tuple[Spec, list[Spec]]:
    """(the spec, every class of its file) for a class name of the bundled specs or of a YAML
    file given as `FILE.yaml` (its first class) or `FILE.yaml:CLASS`; an unknown name lists
    the known ones."""
    path_text, _, wanted = name_or_file.partition(".yaml:")
    if name_or_file.endswith(".yaml") or wanted:
        path = Path(path_text if wanted else name_or_file[:-5]).with_suffix(".yaml")
        specs = load_spec_file(path)
        if not wanted:
            return specs[0], specs
        for spec in specs:
            if spec.name == wanted:
                return spec, specs
        raise UsageError(f"{path}: no class {wanted!r} (it has {', '.join(s.name for s in specs)})")
    known = {}
    for path in builtin_spec_files():
        for spec in load_spec_file(path):
            known.setdefault(spec.name, (spec, None))
            if spec.name == name_or_file:
                return spec, load_spec_file(path)
    raise UsageError(f"unknown spec {name_or_file!r}; known: {', '.join(sorted(known))} (or a FILE.yaml of your own)")


def evaluate_spec(spec: Spec, values_si, masses_kg=None, *, resamples: int = 1000, seed: int = 0) -> SpecVerdict:
    """The verdict of a sample (one value of the spec's measure per rock, SI; masses for a
    mass basis) against a spec class: per control point D at its percent on the rocks' own
    curve (agg_core.gradation.d_values) with a 95% bootstrap interval over the rocks; pass when
    the interval lies within the limits, fail when it lies outside them, else undecided (and
    undecided where a small sample may lack the tail a limit asks for: MIN_ROCKS_FOR_EXTREMES)."""
    values = np.asarray(values_si, float)
    weights = None if spec.basis == "count" else np.asarray(masses_kg, float)
    keep = np.isfinite(values) & (values > 0) & (np.isfinite(weights) & (weights > 0) if weights is not None else True)
    values = values[keep]
    weights = weights[keep] if weights is not None else None
    verdict = SpecVerdict(spec, int(len(values)))
    if len(values) == 0:
        for point in spec.points:
            verdict.points.append(PointVerdict(point, np.nan, np.nan, np.nan, "undecided"))
        return verdict
    percents = [p.percent for p in spec.points]
    measured = d_values(values, weights, percents)
    rng = np.random.default_rng(seed)
    draws = np.empty((resamples, len(percents)))
    for index in range(resamples):
        pick = rng.integers(0, len(values), len(values))
        draws[index] = d_values(values[pick], None if weights is None else weights[pick], percents)
    low, high = np.percentile(draws, [2.5, 97.5], axis=0)
    order_weights = np.ones(len(values)) if weights is None else weights[np.argsort(values, kind="stable")]
    positions = 100.0 * (np.cumsum(order_weights) - order_weights / 2) / order_weights.sum()
    for point, value, lo, hi in zip(spec.points, measured, low, high):
        if point.low_si <= lo and hi <= point.high_si:
            status = "pass"
        elif hi < point.low_si or lo > point.high_si:
            status = "fail"
            unseen_tail = (point.percent > positions[-1] and hi < point.low_si) or \
                (point.percent < positions[0] and lo > point.high_si)
            if unseen_tail and len(values) < MIN_ROCKS_FOR_EXTREMES:
                status = "undecided"
        else:
            status = "undecided"
        verdict.points.append(PointVerdict(point, float(value), float(lo), float(hi), status))
    return verdict
