"""Gradation: size distributions of particle samples (dissertation ch. 5 and 10), one
implementation for every stage (2D images, completed 3D rocks).

A Gradation holds per-bin counts and the cumulative percent passing (by count or by mass,
as sieve curves are by mass) of one metric, with summaries of the metrics; Gradations add,
so per-image curves accumulate over a run.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["D_PERCENTS", "STANDARD_BINS", "Gradation", "MetricSummary", "d_values", "gradation", "log_bin_edges",
           "summarise_metric"]

PERCENTILES = (10.0, 30.0, 50.0, 60.0, 90.0)     # D10, D30, D50, D60, D90
#: the D-values every report and message carries (percent passing by the curve's weighting)
D_PERCENTS = (10.0, 15.0, 30.0, 50.0, 60.0, 85.0, 90.0, 100.0)


def d_values(sizes, weights, percents=D_PERCENTS) -> np.ndarray:
    """The size at each percent passing, read on the sample's own cumulative curve, not on
    a histogram's bins: rocks sorted by size, each at the percent passing halfway through
    its own weight (count or mass; Hazen's plotting position, so one rock does not jump the
    curve from 0 to 100), and the size interpolated between them on a log axis as sieve curves
    are drawn. Below the first rock's position the smallest size is given, above the last
    the largest (D100 is the largest rock). NaN for an empty sample."""
    sizes = np.asarray(sizes, float)
    weights = np.ones_like(sizes) if weights is None else np.asarray(weights, float)
    keep = np.isfinite(sizes) & np.isfinite(weights) & (weights > 0) & (sizes > 0)
    sizes, weights = sizes[keep], weights[keep]
    percents = np.asarray(percents, float)
    if len(sizes) == 0:
        return np.full(percents.shape, np.nan)
    order = np.argsort(sizes, kind="stable")
    sizes, weights = sizes[order], weights[order]
    passing = 100.0 * (np.cumsum(weights) - weights / 2) / weights.sum()
    return 10 ** np.interp(percents, passing, np.log10(sizes))


def log_bin_edges(low: float, high: float, per_decade: int = 10) -> np.ndarray:
    """Sieve-like geometric edges covering [low, high]."""
    if not (0 < low < high):
        raise ValueError(f"bin range must satisfy 0 < low < high, got {low}, {high}")
    start, stop = np.floor(np.log10(low) * per_decade), np.ceil(np.log10(high) * per_decade)
    return 10 ** (np.arange(start, stop + 1) / per_decade)


# The bins every report uses (2D photos and completed 3D rocks alike, so their curves compare):
# metric -> (unit, edges). ESD 5 mm - 2 m, FER 1 - 10, mass 1 g - 5 t.
STANDARD_BINS = {"equivalent_diameter_m": ("m", log_bin_edges(0.005, 2.0)),
                 "flat_elongated_ratio": ("1", log_bin_edges(1.0, 10.0, 20)),
                 "mass_kg": ("kg", log_bin_edges(0.001, 5000.0))}


@dataclass(frozen=True)
class MetricSummary:
    name: str
    unit: str
    count: int
    mean: float
    std: float
    min: float
    max: float
    percentiles: tuple[float, ...]
    percentile_values: tuple[float, ...]


def summarise_metric(name: str, unit: str, values, percentiles=PERCENTILES) -> MetricSummary:
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    if len(values) == 0:
        nan = float("nan")
        return MetricSummary(name, unit, 0, nan, nan, nan, nan, tuple(percentiles), tuple(nan for _ in percentiles))
    return MetricSummary(name, unit, len(values), float(values.mean()), float(values.std()), float(values.min()),
                         float(values.max()), tuple(percentiles), tuple(float(v) for v in np.percentile(values, percentiles)))


@dataclass
class Gradation:
    size_metric: str                     # e.g. "equivalent_diameter_m"
    size_unit: str                       # "m" or "kg"
    weighting: str                       # "count" or "mass"
    bin_edges: np.ndarray
    counts: np.ndarray                   # particles per bin [edge_i, edge_i+1)
    weights: np.ndarray                  # what the curve accumulates per bin (count or mass in kg)
    below: float = 0.0                   # weight finer than the first edge
    above: float = 0.0                   # weight coarser than the last edge
    rejected: int = 0
    filters: list[str] = field(default_factory=list)
    # the sample itself (finite sizes and their weights), for D-values on its own curve
    sizes: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sample_weights: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def d_values(self, percents=D_PERCENTS) -> np.ndarray:
        """Sizes at `percents` passing (by this gradation's weighting), interpolated on the
        rocks' own cumulative curve (agg_core.gradation.d_values)."""
        return d_values(self.sizes, self.sample_weights, percents)

    @property
    def sample_size(self) -> int:
        return int(self.counts.sum())

    @property
    def percent_passing(self) -> np.ndarray:
        """Percent (0-100) of the sample finer than each bin's upper edge."""
        total = self.weights.sum() + self.below + self.above
        if total <= 0:
            return np.zeros(len(self.counts))
        return 100.0 * (self.below + np.cumsum(self.weights)) / total

    def __add__(self, other: Gradation) -> Gradation:
        if (other.size_metric, other.weighting) != (self.size_metric, self.weighting) or not np.array_equal(
                other.bin_edges, self.bin_edges):
            raise ValueError("gradations add only with the same metric, weighting and bins")
        return Gradation(self.size_metric, self.size_unit, self.weighting, self.bin_edges, self.counts + other.counts,
                         self.weights + other.weights, self.below + other.below, self.above + other.above,
                         self.rejected + other.rejected, sorted(set(self.filters) | set(other.filters)),
                         np.concatenate([self.sizes, other.sizes]),
                         np.concatenate([self.sample_weights, other.sample_weights]))


def gradation(sizes, bin_edges, *, size_metric: str, size_unit: str, masses=None, rejected: int = 0,
              filters: list[str] | None = None) -> Gradation:
    """Histogram of `sizes` over `bin_edges`; weighted by `masses` (kg) when given, the way
    sieve analyses are, else by count."""
    sizes = np.asarray(sizes, float)
    edges = np.asarray(bin_edges, float)
    if edges.ndim != 1 or len(edges) < 2 or np.any(np.diff(edges) <= 0):
        raise ValueError("bin_edges must be at least two ascending values")
    weights = np.ones_like(sizes) if masses is None else np.asarray(masses, float)
    if weights.shape != sizes.shape:
        raise ValueError(f"{len(weights)} masses for {len(sizes)} sizes")
    finite = np.isfinite(sizes) & np.isfinite(weights)
    sizes, weights = sizes[finite], weights[finite]
    counts, _ = np.histogram(sizes, edges)
    weighted, _ = np.histogram(sizes, edges, weights=weights)
    return Gradation(size_metric, size_unit, "count" if masses is None else "mass", edges, counts.astype(np.int64),
                     weighted, float(weights[sizes < edges[0]].sum()), float(weights[sizes >= edges[-1]].sum()),
                     rejected + int((~finite).sum()), list(filters or []), sizes.copy(), weights.copy())
