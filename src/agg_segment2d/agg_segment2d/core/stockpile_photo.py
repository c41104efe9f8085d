"""One stockpile photo to per-rock measurements (seed ch. 5): instances from a segmenter,
the scale from the 2.25 in. blue calibration ball (or a given scale, flagged as such), 2D
morphology per rock (agg_core.morphology2d), volume and mass from the seed's ellipsoid with
a user-given 3D FER, and the photo's gradations of ESD, 2D FER and mass. Rocks cut by the
image border are measured but left out of the statistics by default: their silhouettes are
truncated."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
import scipy.ndimage
import skimage.filters
from agg_core.gradation import Gradation, MetricSummary, gradation, log_bin_edges, summarise_metric
from agg_core.morphology2d import Ellipsoid, Morphology2D, MorphologyError2D, ellipsoid_from_silhouette, morphology_of_mask

from agg_segment2d.core.instances import BALL, Instances, InstanceSegmenter

__all__ = ["BALL_DIAMETER_M", "BallDetection", "PhotoAnalysis", "PhotoConfig", "RockMeasurement", "RunGradation",
           "Scale", "analyse_photo", "rock_values", "empty_gradations", "find_ball", "photo_gradations"]

BALL_DIAMETER_M = 2.25 * 0.0254        # the seed's stockpile calibration ball, 2.25 in.

SCALE_BALL, SCALE_PARAMETER, SCALE_CAMERA_DISTANCE, SCALE_NONE = "ball", "parameter", "camera_distance", "none"

#: gradation bins: ESD 5 mm - 2 m, 2D FER 1-10, mass 1 g - 5 t (log bins, 10 per decade)
GRADATION_BINS = {"equivalent_diameter_m": ("m", log_bin_edges(0.005, 2.0)),
                  "flat_elongated_ratio": ("1", log_bin_edges(1.0, 10.0, 20)),
                  "mass_kg": ("kg", log_bin_edges(0.001, 5000.0))}


@dataclass(frozen=True)
class PhotoConfig:
    ball_diameter_m: float = BALL_DIAMETER_M
    fer_3d: float = 2.0                 # seed table 5-2: median 3D FER of its riprap 1.89-1.97
    specific_gravity: float = 2.65
    exclude_border: bool = True
    scale_m_per_px: float = 0.0         # used when no ball is found (0: none)
    focal_px: float = 0.0               # with distance_m: scale = distance / focal (fronto-parallel)
    distance_m: float = 0.0
    min_ball_roundness: float = 0.8     # ball area / its enclosing circle's area


@dataclass(frozen=True)
class BallDetection:
    mask: np.ndarray
    diameter_px: float
    roundness: float
    source: str                         # "model" (the ball class) or "colour"


@dataclass(frozen=True)
class Scale:
    m_per_px: float                     # 0 with source "none"
    source: str
    detail: str


@dataclass
class RockMeasurement:
    instance: int                       # label in the instance image
    score: float
    bbox_xywh: tuple[int, int, int, int]
    touches_border: bool
    area_px: int
    morphology: Morphology2D | None     # None without a scale
    ellipsoid: Ellipsoid | None
    window: tuple[slice, slice] | None = None    # the rock's bounding slices in the image

    def mask(self, labels: np.ndarray) -> np.ndarray:
        """The rock's mask cropped to `window` (labels: the analysis's instance image)."""
        return labels[self.window] == self.instance


@dataclass
class PhotoAnalysis:
    instances: Instances
    rocks: list[RockMeasurement]
    ball: BallDetection | None
    scale: Scale
    gradations: dict[str, Gradation] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)


def _touches_border(mask: np.ndarray) -> bool:
    return bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())


def _roundness(mask: np.ndarray) -> tuple[float, float]:
    """(area / enclosing-circle area, diameter in px). The enclosing circle of the pixel
    centres, widened by half a pixel, is the diameter: a ball partly hidden behind a rock
    or dark on its shaded side keeps its outline where an area-equivalent one would shrink."""
    points = cv2.findNonZero(mask.astype(np.uint8))
    (_, _), radius = cv2.minEnclosingCircle(points)
    area = float(mask.sum())
    return area / (np.pi * (radius + 0.5) ** 2), 2 * radius + 1


def _is_blue(rgb: np.ndarray, mask: np.ndarray) -> bool:
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB)
    b_star = float(np.median(lab[..., 2][mask])) - 128
    return b_star < -12


def find_ball(rgb: np.ndarray, instances: Instances, config: PhotoConfig = PhotoConfig()) -> tuple[BallDetection | None, str]:
    """The calibration ball: the model's ball instances, checked for being round, blue and
    clear of the border; without a ball class (the watershed baseline) the roundest blue
    blob. Returns (detection or None, why none)."""
    candidates = [instances.labels == (i + 1) for i in np.flatnonzero(instances.classes == BALL)]
    source = "model"
    if not candidates:
        # strongly blue seeds grown into the ball's paler, shaded side (hysteresis on b*)
        b_star = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB)[..., 2].astype(np.float32) - 128
        blue = skimage.filters.apply_hysteresis_threshold(-b_star, 10, 20).astype(np.uint8)
        count, components = cv2.connectedComponents(blue)
        areas = np.bincount(components.ravel(), minlength=count)
        limit = 0.05 * rgb.shape[0] * rgb.shape[1]
        candidates = [components == c for c in range(1, count) if 20 <= areas[c] <= limit]
        source = "colour"
    if not candidates:
        return None, "no calibration ball in the image"
    reasons, accepted = [], []
    for mask in candidates:
        if _touches_border(mask):
            reasons.append("cut by the image border")
            continue
        roundness, diameter = _roundness(mask)
        if roundness < config.min_ball_roundness:
            reasons.append(f"not round (fill {roundness:.2f} of its circle)")
            continue
        if not _is_blue(rgb, mask):
            reasons.append("not blue")
            continue
        accepted.append(BallDetection(mask, diameter, roundness, source))
    if not accepted:
        return None, f"ball candidate(s) rejected: {', '.join(sorted(set(reasons)))}"
    return max(accepted, key=lambda b: b.roundness), ""


def _scale(ball: BallDetection | None, why: str, config: PhotoConfig) -> Scale:
    if ball is not None:
        return Scale(config.ball_diameter_m / ball.diameter_px, SCALE_BALL,
                     f"ball {ball.diameter_px:.1f} px = {config.ball_diameter_m * 1000:.1f} mm ({ball.source})")
    if config.scale_m_per_px > 0:
        return Scale(config.scale_m_per_px, SCALE_PARAMETER, f"{why}; scale from the parameter")
    if config.focal_px > 0 and config.distance_m > 0:
        return Scale(config.distance_m / config.focal_px, SCALE_CAMERA_DISTANCE,
                     f"{why}; scale from the focal length and a distance of {config.distance_m} m")
    return Scale(0.0, SCALE_NONE, f"{why}; no scale given: sizes in pixels only")


def empty_gradations() -> dict[str, Gradation]:
    return {name: gradation([], edges, size_metric=name, size_unit=unit, masses=[] if name == "mass_kg" else None)
            for name, (unit, edges) in GRADATION_BINS.items()}


def photo_gradations(rocks: list[RockMeasurement], *, exclude_border: bool, specific_gravity: float) -> dict[str, Gradation]:
    values = rock_values(rocks, exclude_border=exclude_border, specific_gravity=specific_gravity)
    rejected = len(rocks) - len(values["equivalent_diameter_m"])
    filters = ["touches_border=false"] if exclude_border else []
    result = {}
    for name, (unit, edges) in GRADATION_BINS.items():
        # sieve-like: the mass curve accumulates mass, the others count rocks
        masses = np.nan_to_num(values[name]) if name == "mass_kg" else None
        result[name] = gradation(values[name], edges, size_metric=name, size_unit=unit, masses=masses,
                                 rejected=rejected, filters=filters)
    return result


def analyse_photo(rgb: np.ndarray, segmenter: InstanceSegmenter, config: PhotoConfig = PhotoConfig()) -> PhotoAnalysis:
    instances = segmenter.segment(rgb)
    ball, why = find_ball(rgb, instances, config)
    scale = _scale(ball, why, config)
    rocks_only = instances.rocks()
    rocks, problems = [], []
    height, width = rocks_only.labels.shape
    # per rock its bounding slice: work on the crop, not the whole image, for each of hundreds
    for index, window in enumerate(scipy.ndimage.find_objects(rocks_only.labels, max_label=rocks_only.count)):
        if window is None:
            continue
        mask = rocks_only.labels[window] == index + 1
        rows, columns = window
        morphology, ellipsoid = None, None
        if scale.m_per_px > 0:
            try:
                morphology = morphology_of_mask(mask, scale.m_per_px)
                ellipsoid = ellipsoid_from_silhouette(morphology.feret_max_m, morphology.feret_min_m, config.fer_3d)
            except MorphologyError2D as error:
                problems.append(f"instance {index + 1}: {error}")
        touches = rows.start == 0 or columns.start == 0 or rows.stop == height or columns.stop == width
        bbox = (columns.start, rows.start, columns.stop - columns.start, rows.stop - rows.start)
        rocks.append(RockMeasurement(index + 1, float(rocks_only.scores[index]), bbox, bool(touches),
                                     int(mask.sum()), morphology, ellipsoid, window))
    analysis = PhotoAnalysis(rocks_only, rocks, ball, scale, problems=problems)
    if scale.m_per_px > 0:
        analysis.gradations = photo_gradations(rocks, exclude_border=config.exclude_border,
                                               specific_gravity=config.specific_gravity)
    return analysis


class RunGradation:
    """Gradations accumulated over a run of photos (a belt shift, a stockpile walk-around)
    with the per-rock values behind their summaries (D10 ... D90)."""

    UNITS = {name: unit for name, (unit, _) in GRADATION_BINS.items()}

    def __init__(self) -> None:
        self.gradations = empty_gradations()
        self.values: dict[str, list[float]] = {name: [] for name in GRADATION_BINS}
        self.photos = 0

    def add(self, analysis: PhotoAnalysis, *, exclude_border: bool, specific_gravity: float) -> None:
        if not analysis.gradations:
            return                                     # no scale: nothing comparable to add
        self.photos += 1
        for name, photo in analysis.gradations.items():
            self.gradations[name] = self.gradations[name] + photo
        for name, values in rock_values(analysis.rocks, exclude_border=exclude_border,
                                        specific_gravity=specific_gravity).items():
            self.values[name].extend(values)

    def summaries(self) -> dict[str, MetricSummary]:
        return {name: summarise_metric(name, self.UNITS[name], values) for name, values in self.values.items()}


def rock_values(rocks: list[RockMeasurement], *, exclude_border: bool, specific_gravity: float) -> dict[str, list[float]]:
    kept = [r for r in rocks if r.morphology is not None and not (exclude_border and r.touches_border)]
    return {"equivalent_diameter_m": [r.morphology.equivalent_diameter_m for r in kept],
            "flat_elongated_ratio": [r.morphology.flat_elongated_ratio for r in kept],
            "mass_kg": [r.ellipsoid.mass_kg(specific_gravity) if r.ellipsoid else float("nan") for r in kept]}
