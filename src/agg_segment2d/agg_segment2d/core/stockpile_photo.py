"""One stockpile photo to per-rock measurements (seed ch. 5): instances from a segmenter,
the scale from the 2.25 in. blue calibration ball (or a given scale, flagged as such), 2D
morphology per rock (agg_core.morphology2d), volume and mass from the seed's ellipsoid with
a user-given 3D FER, and the photo's gradations of ESD, 2D FER and mass. Rocks cut by the
image border are measured but left out of the statistics by default: their silhouettes are
truncated."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
import scipy.ndimage
import skimage.filters
import skimage.segmentation
from agg_core.gradation import STANDARD_BINS, Gradation, MetricSummary, gradation, summarise_metric
from agg_core.morphology2d import (
    Ellipsoid,
    Morphology2D,
    MorphologyError2D,
    ellipsoid_from_silhouette,
    enclosing_circle,
    morphology_of_mask,
)
from agg_core.rig import STOCKPILE_BALL_DIAMETER_M

from agg_segment2d.core.instances import BALL, Instances, InstanceSegmenter

__all__ = ["BALL_DIAMETER_M", "BallDetection", "PhotoAnalysis", "PhotoConfig", "PhotoResult", "PhotoRun",
           "RockMeasurement", "RunGradation", "Scale", "analyse_photo", "empty_gradations", "find_ball",
           "SPEC_MEASURES", "photo_gradations", "photo_summaries", "photo_overlay", "rock_values", "spec_measures",
           "touches_border", "undistorted"]

BALL_DIAMETER_M = STOCKPILE_BALL_DIAMETER_M        # the seed's stockpile calibration ball

SCALE_BALL, SCALE_PARAMETER, SCALE_CAMERA_DISTANCE, SCALE_NONE = "ball", "parameter", "camera_distance", "none"

#: gradation bins: ESD 5 mm - 2 m, 2D FER 1-10, mass 1 g - 5 t (log bins, 10 per decade)
GRADATION_BINS = STANDARD_BINS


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

    def __post_init__(self) -> None:
        for name in ("ball_diameter_m", "specific_gravity"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)}: must be positive")
        if not self.fer_3d >= 1:
            raise ValueError(f"fer_3d={self.fer_3d}: must be at least 1 (c/a with c >= a)")
        if self.scale_m_per_px < 0 or self.distance_m < 0 or self.focal_px < 0:
            raise ValueError("scale_m_per_px, distance_m and focal_px must not be negative")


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


def touches_border(mask: np.ndarray) -> bool:
    return bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())


def _is_blue(rgb: np.ndarray, mask: np.ndarray) -> bool:
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB)
    b_star = float(np.median(lab[..., 2][mask])) - 128
    return b_star < -12


def find_ball(rgb: np.ndarray, instances: Instances, config: PhotoConfig = PhotoConfig()) -> tuple[BallDetection | None, str]:
    """The calibration ball: the model's ball instances, checked for being round, blue and
    clear of the border; when none passes (or the segmenter has no ball class, as the
    watershed), the roundest blue blob, checked the same way. Returns (detection or None,
    why none)."""
    reasons = []
    model_masks = [instances.labels == (i + 1) for i in np.flatnonzero(instances.classes == BALL)]
    # the model's ball first; when it has none (or none passes the checks), the colour blobs
    for source, candidates in (("model", model_masks), ("colour", None)):
        if candidates is None:
            candidates = _blue_blobs(rgb)
        accepted = []
        for mask in candidates:
            if touches_border(mask):
                reasons.append("cut by the image border")
                continue
            roundness, diameter = enclosing_circle(mask)
            if roundness < config.min_ball_roundness:
                reasons.append(f"not round (fill {roundness:.2f} of its circle)")
                continue
            if not _is_blue(rgb, mask):
                reasons.append("not blue")
                continue
            accepted.append(BallDetection(mask, diameter, roundness, source))
        if accepted:
            return max(accepted, key=lambda b: b.roundness), ""
    if not reasons:
        return None, "no calibration ball in the image"
    return None, f"ball candidate(s) rejected: {', '.join(sorted(set(reasons)))}"


def _blue_blobs(rgb: np.ndarray) -> list[np.ndarray]:
    """Strongly blue seeds grown into the ball's paler, shaded side (hysteresis on b*)."""
    b_star = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB)[..., 2].astype(np.float32) - 128
    blue = skimage.filters.apply_hysteresis_threshold(-b_star, 10, 20).astype(np.uint8)
    count, components = cv2.connectedComponents(blue)
    areas = np.bincount(components.ravel(), minlength=count)
    limit = 0.05 * rgb.shape[0] * rgb.shape[1]
    return [components == c for c in range(1, count) if 20 <= areas[c] <= limit]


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
        self.measures: dict[str, list[float]] = {name: [] for name in SPEC_MEASURES}   # for spec verdicts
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
        for name, values in spec_measures(analysis.rocks, exclude_border=exclude_border,
                                          specific_gravity=specific_gravity).items():
            self.measures[name].extend(values)

    def spec_verdict(self, spec):
        """The run's rocks (those its gradations count) against a specification class."""
        from agg_core.specs import evaluate_spec

        return evaluate_spec(spec, self.measures[spec.measure], self.measures["mass"])

    def summaries(self) -> dict[str, MetricSummary]:
        return _summaries(self.values)

    def reports(self, metric: str = "", bin_edges=None) -> dict[str, tuple[Gradation, MetricSummary]]:
        """(gradation, summary) per metric (all when `metric` is empty), over the run's own bins
        or re-binned from the rocks' values over `bin_edges` (SI; ValueError when not ascending)."""
        if metric and metric not in GRADATION_BINS:
            raise ValueError(f"metric {metric!r}: choose {', '.join(GRADATION_BINS)} (or none for all)")
        summaries = self.summaries()
        result = {}
        for name in [metric] if metric else list(GRADATION_BINS):
            accumulated = self.gradations[name]
            if bin_edges is not None and len(bin_edges):
                values = np.asarray(self.values[name], float)
                masses = np.nan_to_num(values) if name == "mass_kg" else None
                # gradation() counts the non-finite values as rejected itself
                rejected = accumulated.rejected - int(np.sum(~np.isfinite(values)))
                accumulated = gradation(values, bin_edges, size_metric=name, size_unit=accumulated.size_unit,
                                        masses=masses, rejected=rejected, filters=accumulated.filters)
            result[name] = (accumulated, summaries[name])
        return result


def _summaries(values: dict[str, list[float]]) -> dict[str, MetricSummary]:
    return {name: summarise_metric(name, RunGradation.UNITS[name], v) for name, v in values.items()}


def photo_summaries(analysis: PhotoAnalysis, *, exclude_border: bool, specific_gravity: float) -> dict[str, MetricSummary]:
    """D10 ... D90 of one photo's rocks (those its gradations count)."""
    return _summaries(rock_values(analysis.rocks, exclude_border=exclude_border, specific_gravity=specific_gravity))


def undistorted(rgb: np.ndarray, camera) -> tuple[np.ndarray, float]:
    """The photo with its lens distortion undone and the focal length (px) for a
    camera-distance scale, when `camera` (k (3, 3), distortion, width, height: a validated
    CameraIntrinsics) is of the photo's size; else the photo as it is and 0."""
    if camera is None or (camera.width, camera.height) != (rgb.shape[1], rgb.shape[0]):
        return rgb, 0.0
    focal_px = float(np.sqrt(camera.k[0, 0] * camera.k[1, 1]))
    if np.any(camera.distortion):
        rgb = cv2.undistort(rgb, camera.k, camera.distortion)
    return rgb, focal_px


@dataclass
class PhotoResult:
    """Everything one photo of a run gives: its analysis, the photo as analysed (undistorted)
    and its overlay, its own gradations' summaries, the run's gradations and summaries so far
    (empty when the photo had no scale: nothing comparable was added), and what was odd."""
    analysis: PhotoAnalysis
    rgb: np.ndarray
    overlay: np.ndarray
    photo_summaries: dict[str, MetricSummary]
    run_gradations: dict[str, Gradation]
    run_summaries: dict[str, MetricSummary]
    notes: list[str]

    @property
    def labels(self) -> np.ndarray:
        """One instance id per pixel, as uint16 (0: none)."""
        return np.minimum(self.analysis.instances.labels, 65535).astype(np.uint16)

    @property
    def size_note(self) -> str:
        measured = [r for r in self.analysis.rocks if r.morphology is not None]
        return (f"median ESD {np.median([r.morphology.equivalent_diameter_m for r in measured]) * 1000:.0f} mm"
                if measured else "no sizes")


class PhotoRun:
    """A run of photos (a belt shift, a stockpile walk-around): each photo undistorted with
    its camera, segmented and measured (analyse_photo), and added to the run's gradation."""

    def __init__(self, segmenter: InstanceSegmenter, config: PhotoConfig = PhotoConfig()) -> None:
        self.segmenter = segmenter
        self.config = config
        self.gradation = RunGradation()
        self.sample = 1                   # the run's samples, counted from 1; reset() starts the next
        self._lock = threading.Lock()     # a service asks while the worker adds

    def reports(self, metric: str = "", bin_edges=None) -> dict[str, tuple[Gradation, MetricSummary]]:
        """The current sample's gradations so far (RunGradation.reports)."""
        with self._lock:
            return self.gradation.reports(metric, bin_edges)

    def spec_verdict(self, spec):
        """The current sample against a specification class (RunGradation.spec_verdict)."""
        with self._lock:
            return self.gradation.spec_verdict(spec)

    def reset(self) -> int:
        """Start a new sample: the gradations so far are dropped; its number is returned."""
        with self._lock:
            self.gradation = RunGradation()
            self.sample += 1
            return self.sample

    def analyse(self, rgb: np.ndarray, camera=None) -> PhotoResult:
        rgb, focal_px = undistorted(rgb, camera)
        config = replace(self.config, focal_px=focal_px)
        analysis = analyse_photo(rgb, self.segmenter, config)
        notes = ([analysis.scale.detail] if analysis.scale.source != SCALE_BALL else []) + analysis.problems
        options = {"exclude_border": config.exclude_border, "specific_gravity": config.specific_gravity}
        run_gradations, run_summaries = {}, {}
        if analysis.gradations:
            with self._lock:
                self.gradation.add(analysis, **options)
                run_gradations, run_summaries = dict(self.gradation.gradations), self.gradation.summaries()
        return PhotoResult(analysis, rgb, photo_overlay(rgb, analysis), photo_summaries(analysis, **options),
                           run_gradations, run_summaries, notes)


#: outline colours: rocks cycle through these, rocks cut by the border are grey, the ball blue
_PALETTE = np.array([(255, 80, 80), (80, 220, 80), (255, 200, 40), (230, 80, 230), (60, 220, 220), (255, 140, 0)],
                    np.uint8)


def photo_overlay(rgb: np.ndarray, analysis: PhotoAnalysis) -> np.ndarray:
    """The photo with every rock outlined (all at once: the pixels on a label boundary,
    coloured by their rock), the ball circled and the count and scale written."""
    from agg_segment2d.core.overlay import draw_outlines, label_text

    labels = analysis.instances.labels
    edges = skimage.segmentation.find_boundaries(labels, mode="inner") & (labels > 0)
    colours = _PALETTE[labels % len(_PALETTE)]
    border = np.zeros(analysis.instances.count + 1, bool)
    border[[r.instance for r in analysis.rocks if r.touches_border]] = True
    colours[border[labels]] = (128, 128, 128)
    overlay = np.ascontiguousarray(rgb).copy()
    overlay[edges] = colours[edges]
    if analysis.ball is not None:
        overlay = draw_outlines(overlay, [(analysis.ball.mask, (0, 90, 255))], thickness=2)
    scale = (f"{analysis.scale.m_per_px * 1000:.3f} mm/px ({analysis.scale.source})"
             if analysis.scale.source != SCALE_NONE else "no scale")
    return label_text(overlay, [f"{len(analysis.rocks)} rocks, {scale}"])


#: the specification measures (agg_core.specs.MEASURES) a photo gives: a silhouette's L min is the
#: rock's intermediate dimension as it lies, its L max the longest; no shortest dimension
SPEC_MEASURES = ("intermediate_dimension", "longest_dimension", "equivalent_diameter", "mass")


def spec_measures(rocks: list[RockMeasurement], *, exclude_border: bool, specific_gravity: float
                  ) -> dict[str, list[float]]:
    kept = [r for r in rocks if r.morphology is not None and not (exclude_border and r.touches_border)]
    return {"intermediate_dimension": [r.morphology.feret_min_m for r in kept],
            "longest_dimension": [r.morphology.feret_max_m for r in kept],
            "equivalent_diameter": [r.morphology.equivalent_diameter_m for r in kept],
            "mass": [r.ellipsoid.mass_kg(specific_gravity) if r.ellipsoid else float("nan") for r in kept]}


def rock_values(rocks: list[RockMeasurement], *, exclude_border: bool, specific_gravity: float) -> dict[str, list[float]]:
    kept = [r for r in rocks if r.morphology is not None and not (exclude_border and r.touches_border)]
    return {"equivalent_diameter_m": [r.morphology.equivalent_diameter_m for r in kept],
            "flat_elongated_ratio": [r.morphology.flat_elongated_ratio for r in kept],
            "mass_kg": [r.ellipsoid.mass_kg(specific_gravity) if r.ellipsoid else float("nan") for r in kept]}
