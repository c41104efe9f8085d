"""Per-rock 3D analysis of a segmented stockpile (seed ch. 10): every instance's shape
percentage (SP), its completed shape, the completed rock's morphology and mass, the filters
(rocks seen less than the SP threshold, or segmented with less confidence than the score
threshold, are completed and reported but left out of the statistics), and the stockpile's
gradations by count and by mass.

The seed found the completed volumes systematically low (it regressed predicted ~ 70% of the
true volume on its re-engineered piles, 80% on field piles) and proposes a correction; it is
an option here, applied to separate `corrected_*` values, never to the raw ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from agg_core.gradation import STANDARD_BINS, Gradation, MetricSummary, gradation, summarise_metric
from agg_core.morphology3d import Morphology3D, MorphologyError
from agg_core.pointsampling import farthest_point_indices
from agg_core.units import WATER_DENSITY_KG_M3

from agg_complete.core.completion import STRAY_STD_RATIO, measure_completed, projected_to_local_planes, without_stray_points
from agg_complete.core.shape_percentage import DEFAULT_SP_THRESHOLD, passes_sp, shape_percentage

__all__ = ["VOLUME_CORRECTIONS", "CompletedRock", "StockpileAnalysis", "StockpileConfig", "analyse_instances",
           "volume_correction_factor"]

# name -> (factor, where it comes from)
VOLUME_CORRECTIONS = {
    "none": (1.0, "no correction"),
    "seed_densely_stacked": (1 / 0.70, "seed ch. 10: completed volumes ~70% of the truth on densely stacked piles"),
    "seed_flat_layered": (1 / 0.80, "seed ch. 10: completed volumes ~80% of the truth on flat-layered field piles"),
    # this pipeline's own bias on simulated LiDAR piles: the median completed / true volume of
    # the accepted rocks of the validation piles, printed by agg eval stockpile --dataset data/piles_val
    "sim_validation": (1 / 1.055, "median completed/true volume 1.055 on the simulated validation piles"),
}


def volume_correction_factor(name_or_factor: str) -> tuple[str, float, str]:
    """(name, factor, detail) for a preset name or a positive number given as text."""
    key = str(name_or_factor).strip()
    if key in VOLUME_CORRECTIONS:
        factor, detail = VOLUME_CORRECTIONS[key]
        return key, factor, detail
    try:
        factor = float(key)
    except ValueError:
        raise ValueError(f"volume correction {name_or_factor!r}: give one of {', '.join(VOLUME_CORRECTIONS)} "
                         "or a positive factor") from None
    if not np.isfinite(factor) or factor <= 0:
        raise ValueError(f"volume correction {name_or_factor!r}: the factor must be positive")
    return "factor", factor, f"user factor {factor:g}"


@dataclass(frozen=True)
class StockpileConfig:
    sp_threshold: float = DEFAULT_SP_THRESHOLD
    sp_directions: int = 1000
    specific_gravity: float = 2.65
    min_points: int = 30                 # fewer observed points carry no shape to complete
    volume_correction: str = "none"
    # instances the segmenter is less sure of are mostly two rocks merged or half a rock: their
    # completions are reported but left out of the statistics, like low-SP ones (the ScoreNet
    # predicts the instance's IoU)
    min_instance_score: float = 0.9
    # drop statistical outliers of each partial before completing it: stray points of a
    # neighbour stretch the partial's normalisation radius and inflate the completed rock
    clean_partial: bool = True
    # how far out a point must lie to be dropped (sigmas of the mean neighbour distance); too
    # low also drops the sparse flanks a scan sees at grazing angles, and with them the height
    partial_std_ratio: float = 3.0
    # each (cleaned) partial's points moved onto the plane of this many neighbours before it
    # is completed and measured (projected_to_local_planes; 0: off). How much to smooth
    # depends on the sensor's noise, so each rig's graph sets it (LiDAR 10, stereo 40)
    smooth_partial_neighbours: int = 0
    # a rock that enters the statistics (its SP and score pass) is completed from this many
    # turns of its partial about the vertical, united (ShapeCompleter.complete); the others,
    # reported only, from one, which keeps a 200k-point pile within the time budget
    completion_views: int = 4
    # the observed (cleaned) points join the completed ones in the measured hull
    # (measure_completed): the network's output is a smoothed guess where points were seen
    hull_with_observed: bool = True
    # the completed cloud's stray points (the point deconvolution's scatter) are dropped
    # beyond this many sigmas before the hull is measured (measure_completed)
    completed_std_ratio: float = STRAY_STD_RATIO
    # larger instances are thinned (farthest points) before anything else: the shape
    # percentage and the completion need the shape, not every point of a dense scan
    max_points_per_rock: int = 200_000

    def __post_init__(self) -> None:
        if self.sp_directions < 10 or self.min_points < 10 or self.max_points_per_rock < self.min_points:
            raise ValueError(f"sp_directions {self.sp_directions} and min_points {self.min_points} must be >= 10, "
                             f"max_points_per_rock {self.max_points_per_rock} >= min_points")
        if not 1 <= self.completion_views <= 16:
            raise ValueError(f"completion_views {self.completion_views}: must lie in [1, 16]")
        if self.smooth_partial_neighbours != 0 and not 3 <= self.smooth_partial_neighbours <= 1000:
            raise ValueError(f"smooth_partial_neighbours {self.smooth_partial_neighbours}: 0 (off) or in [3, 1000]")
        for name in ("partial_std_ratio", "completed_std_ratio"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} {getattr(self, name)}: must be positive")
        if not 0.0 <= self.sp_threshold <= 1.0:
            raise ValueError(f"sp_threshold {self.sp_threshold}: must lie in [0, 1]")
        if not 0.0 <= self.min_instance_score <= 1.0:
            raise ValueError(f"min_instance_score {self.min_instance_score}: must lie in [0, 1]")
        if self.specific_gravity <= 0:
            raise ValueError(f"specific_gravity {self.specific_gravity}: must be positive")
        volume_correction_factor(self.volume_correction)

    @property
    def density_kg_m3(self) -> float:
        return self.specific_gravity * WATER_DENSITY_KG_M3


@dataclass
class CompletedRock:
    instance_id: int
    partial: np.ndarray                  # (N, 3) m, the observed points
    shape_percentage: float
    instance_score: float = 1.0          # the segmenter's confidence (1 when it gives none)
    completed: np.ndarray | None = None  # (M, 3) m
    morphology: Morphology3D | None = None
    mass_kg: float = float("nan")
    corrected_volume_m3: float = float("nan")
    corrected_mass_kg: float = float("nan")
    accepted: bool = False
    diagnostic: str = ""


@dataclass
class StockpileAnalysis:
    rocks: list[CompletedRock]
    gradations: dict[str, Gradation] = field(default_factory=dict)
    summaries: dict[str, MetricSummary] = field(default_factory=dict)
    correction: tuple[str, float, str] = ("none", 1.0, "no correction")
    sp_threshold: float = DEFAULT_SP_THRESHOLD
    density_kg_m3: float = 2.65 * WATER_DENSITY_KG_M3

    @property
    def accepted(self) -> list[CompletedRock]:
        return [r for r in self.rocks if r.accepted]

    @property
    def completed_count(self) -> int:
        return sum(1 for r in self.rocks if r.morphology is not None)


def _degenerate(points: np.ndarray) -> str:
    """Why a partial has no 3D shape to complete ('' when it has one)."""
    spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False) / np.sqrt(len(points))
    if spread[0] <= 1e-6:
        return "degenerate partial shape: all points coincide"
    if spread[1] < 0.02 * spread[0]:
        return f"degenerate partial shape: the points lie on a line ({spread[1] * 1000:.2f} mm across it)"
    return ""


def _passes_filters(rock: CompletedRock, config: StockpileConfig) -> bool:
    """The statistics' filters: the seed's shape percentage (passes_sp) and the segmentation score."""
    return passes_sp(rock.shape_percentage, config.sp_threshold) and rock.instance_score >= config.min_instance_score


def _prepared_partial(points: np.ndarray, config: StockpileConfig) -> np.ndarray:
    """What the network completes and the hull includes: the partial less its stray points,
    smoothed when asked."""
    if config.clean_partial:
        points = without_stray_points(points, std_ratio=config.partial_std_ratio)
    if config.smooth_partial_neighbours:
        points = projected_to_local_planes(points, config.smooth_partial_neighbours)
    return points


def analyse_instances(instances: list[tuple[int, np.ndarray]], completer, config: StockpileConfig = StockpileConfig(),
                      *, scores: dict[int, float] | None = None,
                      unreadable: dict[int, str] | None = None) -> StockpileAnalysis:
    """instances: (id, (N, 3) points in m); scores: the segmenter's confidence per id (absent:
    1); unreadable: instances whose points could not be read, with the reason (reported as
    diagnosed rocks, counted as left out). Rocks that cannot be completed keep a diagnostic;
    the rest of the pile is analysed all the same. A rock is accepted when SP >= sp_threshold
    and its score >= min_instance_score."""
    scores = scores or {}
    correction = volume_correction_factor(config.volume_correction)
    rocks, to_complete = [], []
    for instance_id, points in instances:
        points = np.asarray(points, np.float64).reshape(-1, 3)
        points = points[np.isfinite(points).all(axis=1)]
        if len(points) > config.max_points_per_rock:
            points = points[farthest_point_indices(points, config.max_points_per_rock)]
        rock = CompletedRock(int(instance_id), points, float("nan"), float(scores.get(int(instance_id), 1.0)))
        rocks.append(rock)
        if len(points) < config.min_points:
            rock.diagnostic = f"too few points ({len(points)} < {config.min_points})"
            continue
        rock.diagnostic = _degenerate(points)
        if rock.diagnostic:
            continue
        rock.shape_percentage = shape_percentage(points, directions=config.sp_directions)
        to_complete.append(rock)
    inputs = [_prepared_partial(r.partial, config) for r in to_complete]
    views = [config.completion_views if _passes_filters(r, config) else 1 for r in to_complete]
    for rock, observed, completed in zip(to_complete, inputs, completer.complete(inputs, views)):
        rock.completed = completed
        try:
            rock.morphology = measure_completed(completed, observed if config.hull_with_observed else None,
                                                std_ratio=config.completed_std_ratio)
        except (MorphologyError, ValueError) as error:      # qhull raises ValueError subclasses
            rock.diagnostic = f"completed shape not measurable: {error}"
            continue
        rock.mass_kg = rock.morphology.volume_m3 * config.density_kg_m3
        rock.corrected_volume_m3 = rock.morphology.volume_m3 * correction[1]
        rock.corrected_mass_kg = rock.corrected_volume_m3 * config.density_kg_m3
        rock.accepted = _passes_filters(rock, config)
    for instance_id, reason in (unreadable or {}).items():
        rocks.append(CompletedRock(int(instance_id), np.zeros((0, 3)), float("nan"),
                                   float(scores.get(int(instance_id), 1.0)), diagnostic=reason))
    analysis = StockpileAnalysis(rocks, correction=correction, sp_threshold=config.sp_threshold,
                                 density_kg_m3=config.density_kg_m3)
    analysis.gradations, analysis.summaries = stockpile_gradations(rocks, config, correction[1])
    return analysis


def stockpile_gradations(rocks: list[CompletedRock], config: StockpileConfig, correction: float
                         ) -> tuple[dict[str, Gradation], dict[str, MetricSummary]]:
    """ESD and 3D FER by count, mass by mass, over the accepted rocks; the mass curve uses the
    corrected masses when a correction is asked (it says so in its filters)."""
    accepted = [r for r in rocks if r.accepted]
    rejected = len(rocks) - len(accepted)
    filters = [f"shape_percentage>={config.sp_threshold:g}"]
    if config.min_instance_score > 0:
        filters.append(f"instance_score>={config.min_instance_score:g}")
    mass_key = "corrected_mass_kg" if correction != 1.0 else "mass_kg"
    values = {"equivalent_diameter_m": [r.morphology.equivalent_spherical_diameter_m for r in accepted],
              "flat_elongated_ratio": [r.morphology.flat_elongated_ratio for r in accepted],
              "mass_kg": [getattr(r, mass_key) for r in accepted]}
    masses = np.array(values["mass_kg"], float)
    gradations, summaries = {}, {}
    for name, (unit, edges) in STANDARD_BINS.items():
        extra = [f"volume_correction={correction:.3f}"] if name == "mass_kg" and correction != 1.0 else []
        gradations[name] = gradation(values[name], edges, size_metric=name, size_unit=unit,
                                     masses=masses if name == "mass_kg" else None, rejected=rejected,
                                     filters=filters + extra)
        summaries[name] = summarise_metric(name, unit, values[name])
    return gradations, summaries


#: a spec's measure (agg_core.specs.MEASURES) on a completed rock's morphology
_SPEC_MEASURES = {"intermediate_dimension": "intermediate_dimension_m", "longest_dimension": "longest_dimension_m",
                  "shortest_dimension": "shortest_dimension_m", "equivalent_diameter": "equivalent_spherical_diameter_m"}


def spec_verdict(analysis: StockpileAnalysis, spec):
    """The accepted rocks against a specification class (agg_core.specs.evaluate_spec): the
    spec's measure from each completed rock, mass as the gradation uses it (corrected where a
    correction is asked)."""
    from agg_core.specs import evaluate_spec

    accepted = [r for r in analysis.rocks if r.accepted]
    mass_key = "corrected_mass_kg" if analysis.correction[1] != 1.0 else "mass_kg"
    masses = [getattr(r, mass_key) for r in accepted]
    values = masses if spec.measure == "mass" else \
        [getattr(r.morphology, _SPEC_MEASURES[spec.measure]) for r in accepted]
    return evaluate_spec(spec, values, masses)
