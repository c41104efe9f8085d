"""The marker-controlled watershed baseline the seed compares Mask R-CNN against (ch. 5;
as used for ballast trench images): the image is flooded from the regional minima of its
smoothed gradient. It partitions every pixel, ground included, and splits rocks along
shadow edges; that is the behaviour the learned models are measured against.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import skimage.filters
import skimage.morphology
import skimage.segmentation

from agg_segment2d.core.instances import Instances

__all__ = ["WatershedConfig", "WatershedSegmenter"]


@dataclass(frozen=True)
class WatershedConfig:
    blur_sigma_px: float = 2.0          # smoothing before the gradient (texture, noise)
    marker_depth: float = 0.12          # h of the h-minima markers, gradient scaled to [0, 1] (best of 0.04-0.2 on a dev set)
    min_area_share: float = 0.0003      # regions smaller than this share of the image are dropped
    max_area_share: float = 0.2         # and larger ones (ground, sky)
    max_long_side_px: int = 1024


class WatershedSegmenter:
    name = "watershed"

    def __init__(self, config: WatershedConfig = WatershedConfig()):
        self.config = config

    def segment(self, rgb: np.ndarray) -> Instances:
        config = self.config
        height, width = rgb.shape[:2]
        scale = min(1.0, config.max_long_side_px / max(height, width))
        work = cv2.resize(rgb, (round(width * scale), round(height * scale)), interpolation=cv2.INTER_AREA) if scale < 1 else rgb
        gray = cv2.cvtColor(np.ascontiguousarray(work), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
        smooth = cv2.GaussianBlur(gray, (0, 0), config.blur_sigma_px)
        gradient = skimage.filters.sobel(smooth)
        gradient = gradient / max(float(gradient.max()), 1e-9)
        markers = skimage.morphology.label(skimage.morphology.h_minima(gradient, config.marker_depth))
        regions = skimage.segmentation.watershed(gradient, markers)
        areas = np.bincount(regions.ravel())
        keep = (areas >= config.min_area_share * regions.size) & (areas <= config.max_area_share * regions.size)
        keep[0] = False
        relabel = np.zeros(len(areas), np.int32)
        relabel[keep] = np.arange(1, int(keep.sum()) + 1)
        labels = relabel[regions]
        if scale < 1:
            labels = cv2.resize(labels, (width, height), interpolation=cv2.INTER_NEAREST)
        return Instances(labels.astype(np.int32), np.ones(int(keep.sum())))
