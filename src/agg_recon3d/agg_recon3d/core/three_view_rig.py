"""A three-camera rig session: segment each view, tell the calibration ball from the rock,
keep the calibration, reconstruct each rock. Shared by the node and `agg eval three-view`.

Calibration follows the seed's two options (sec. 4.3.1): a triplet showing only the ball
(cameras fixed: captured once, before the rocks, at the spot where the rocks will lie) sets
the calibration for the triplets after it; a ball in view beside the rock is used for that
triplet alone.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import cv2
import numpy as np
from agg_segment2d.core.colour import ColourSegmentation, ColourSegmentationConfig, ColourSegmentationError, segment_colour
from agg_segment2d.core.overlay import draw_outlines, label_text

from agg_recon3d.core.three_view import BallCalibration, ThreeViewConfig, ThreeViewError, ThreeViewResult, reconstruct

__all__ = ["ThreeViewRig", "TripletOutcome", "triplet_overlay"]

_POOL = ThreadPoolExecutor(max_workers=3, thread_name_prefix="three_view")


@dataclass
class TripletOutcome:
    kind: str                                    # "calibration" or "measurement"
    segmentations: dict[str, ColourSegmentation]
    rock_masks: dict[str, np.ndarray] = field(default_factory=dict)
    ball_masks: dict[str, np.ndarray] = field(default_factory=dict)
    result: ThreeViewResult | None = None


@dataclass
class ThreeViewRig:
    config: ThreeViewConfig = field(default_factory=ThreeViewConfig)
    segmentation: ColourSegmentationConfig = field(default_factory=ColourSegmentationConfig)
    ball_min_disc_fill: float = 0.82             # area / enclosing circle: a ball is ~0.95, rocks rarely 0.8
    ball_size_tolerance: float = 0.2             # once calibrated, a ball must match its size this closely
    calibration: BallCalibration | None = None

    def _split(self, view: str, segmentation: ColourSegmentation) -> tuple[np.ndarray | None, np.ndarray | None, bool]:
        """(rock mask, ball mask, a region was cut by the border) of one view."""
        inside = [r for r in segmentation.regions if not r.touches_border]
        cut = any(r.touches_border for r in segmentation.regions)
        expected = self.calibration.diameter_px(view) if self.calibration and view in self.calibration.masks else None

        def ball_like(region) -> bool:
            if region.disc_fill < self.ball_min_disc_fill:
                return False
            if expected is None:
                return True
            return abs(2 * np.sqrt(region.area_px / np.pi) / expected - 1) <= self.ball_size_tolerance

        balls = sorted((r for r in inside if ball_like(r)), key=lambda r: -r.disc_fill)
        ball = balls[0] if balls else None
        rocks = sorted((r for r in inside if r is not ball), key=lambda r: -r.area_px)
        rock = rocks[0] if rocks else None
        return (segmentation.mask(rock.label) if rock else None, segmentation.mask(ball.label) if ball else None,
                cut and rock is None)

    def analyse(self, images: dict[str, np.ndarray]) -> TripletOutcome:
        """Process one triplet of RGB images; raises ThreeViewError naming the view at fault.
        A calibration triplet updates the rig's calibration."""
        views = list(self.config.view_axes)
        for view in views:
            if view not in images:
                raise ThreeViewError(view, "view missing from the triplet")

        def segment(view: str) -> ColourSegmentation | ColourSegmentationError:
            try:
                return segment_colour(images[view], self.segmentation)
            except ColourSegmentationError as error:
                return error

        # OpenCV releases the GIL: the views segment in parallel
        segmented = list(_POOL.map(segment, views))
        segmentations, rocks, balls, cut = {}, {}, {}, []
        for view, segmentation in zip(views, segmented):
            if isinstance(segmentation, ColourSegmentationError):
                raise ThreeViewError(view, str(segmentation))
            segmentations[view] = segmentation
            rock, ball, rock_cut = self._split(view, segmentation)
            if rock is not None:
                rocks[view] = rock
            if ball is not None:
                balls[view] = ball
            if rock_cut:
                cut.append(view)
        if not rocks and len(balls) == len(views):
            self.calibration = BallCalibration(balls, "calibration_triplet")
            return TripletOutcome("calibration", segmentations, ball_masks=balls)
        if cut:
            raise ThreeViewError(cut[0], "rock cut by the image border")
        missing = [v for v in views if v not in rocks]
        if missing:
            raise ThreeViewError(missing[0], "no rock found in the view")
        if len(balls) == len(views):
            calibration = BallCalibration(balls, "in_view")
        elif self.calibration is not None:
            calibration = self.calibration
        else:
            lacking = next(v for v in views if v not in balls)
            raise ThreeViewError(lacking, "no calibration ball in view and no calibration triplet captured yet")
        result = reconstruct(rocks, calibration, self.config)
        return TripletOutcome("measurement", segmentations, rocks, balls, result)


ROCK_OUTLINE = (40, 255, 60)
BALL_OUTLINE = (255, 220, 0)


def triplet_overlay(images: dict[str, np.ndarray], outcome: TripletOutcome, *, height_px: int = 360) -> np.ndarray:
    """The three views side by side at `height_px`, rock outlined green, ball yellow, with
    the view name and (for a measurement) its scale, and the volume and mass on the first."""
    panels = []
    for index, (view, rgb) in enumerate(images.items()):
        panel = draw_outlines(rgb, [(outcome.rock_masks.get(view), ROCK_OUTLINE), (outcome.ball_masks.get(view), BALL_OUTLINE)],
                              thickness=max(2, rgb.shape[0] // 240))
        scale = height_px / panel.shape[0]
        panel = cv2.resize(panel, (max(1, round(panel.shape[1] * scale)), height_px), interpolation=cv2.INTER_AREA)
        lines = [view]
        result = outcome.result
        if result is not None:
            lines.append(f"{result.scale_m_per_px[view] * 1000:.3f} mm/px")
            if index == 0:
                lines += [f"V {result.volume_m3 * 1e6:.0f} cm3 (raw {result.raw_volume_m3 * 1e6:.0f})",
                          f"m {result.mass_kg:.2f} kg"]
        elif outcome.kind == "calibration":
            lines.append("calibration ball")
        panels.append(label_text(panel, lines))
    return np.hstack(panels)
