"""Colour segmentation of rocks against a blue/green background under field light (seed ch. 4.2).

Steps, as in the seed:
  1. CIE L*a*b*: chroma (a*, b*) carries the object/background contrast and little of the
     shading, so sun, shadow and highlights change it far less than they change RGB or L*.
  2. Representative background and foreground colours per colour channel from the pixel
     CDF: its turning points (changes of slope) are found with PELT (Killick et al. 2012,
     the `ruptures` implementation); the steepest stretches are the colour clusters.
  3. Channels whose foreground/background contrast is weak are left out (a grey rock on
     blue shows almost nothing in a*, all in b*).
  4. Gamma colour distance to the foreground colour, d = sum |c - c0|^gamma (gamma 2).
  5. Threshold (adaptive by default), morphological opening and closing, hole filling,
     small regions dropped; regions touching the image border flagged (the seed removes
     them: they are equipment or surroundings, or a rock cut by the frame).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
import ruptures
import skimage.filters
from agg_core.errors import AggError
from agg_core.morphology2d import enclosing_circle

__all__ = ["ColourSegmentation", "ColourSegmentationConfig", "ColourSegmentationError", "Region",
           "representative_colours", "segment_colour"]

CHANNELS = ("a", "b")
#: a* = b* = 0 (grey) on the [0, 1] channel scale
NEUTRAL = 128.0 / 255.0


class ColourSegmentationError(AggError, ValueError):
    """An image that cannot be segmented (empty, wrong shape, no contrast)."""


@dataclass(frozen=True)
class ColourSegmentationConfig:
    max_long_side_px: int = 1024          # larger images are segmented at this size (seed: 1024 x 768)
    gamma: float = 2.0                    # colour-distance exponent (seed: 2)
    threshold: str = "midpoint"           # midpoint | adaptive | hysteresis | otsu
    adaptive_block_fraction: float = 0.125  # adaptive window, share of the image's long side (Bradley: 1/8)
    adaptive_offset: float = 0.15          # Bradley's t: this much below the local mean
    channel_contrast_share: float = 0.35  # a channel is used when its contrast is this share of the best
    min_contrast: float = 0.02            # below this (on the [0, 1] channel scale) nothing stands out
    histogram_bins: int = 128
    chroma_blur_px: float = 2.0           # Gaussian sigma on a* and b* before the statistics
    pelt_penalty: float = 2e-6            # PELT penalty on the histogram density (fractions per bin)
    min_cluster_share: float = 0.0005     # smallest colour cluster taken for an object
    background_cluster_share: float = 0.01  # smallest cluster taken for (shadowed) background
    cool_margin: float = 0.03             # background clusters stay this far on the blue/green side of grey
    opening_px: int = 3
    closing_px: int = 7
    min_region_share: float = 0.0004      # regions smaller than this share of the image are noise
    border_margin_px: int = 1


@dataclass(frozen=True)
class Region:
    label: int
    area_px: int
    bbox: tuple[int, int, int, int]       # x, y, width, height
    touches_border: bool
    disc_fill: float                      # area / area of the minimum enclosing circle (1 for a disc)
    lightness: float                      # mean L* (0-100)


@dataclass
class ColourSegmentation:
    labels: np.ndarray                    # (H, W) int32, 0 background, regions 1..n, at input size
    regions: list[Region]
    channels: tuple[str, ...]             # colour channels used
    background: dict[str, float]          # representative colour per channel, [0, 1] scale
    foreground: dict[str, float]
    scale: float                          # working size / input size
    distance: np.ndarray = field(repr=False, default=None)   # distance map at working size

    def mask(self, label: int) -> np.ndarray:
        return self.labels == label


class _CumulativeL2Cost(ruptures.base.BaseCost):
    """ruptures' l2 cost from running sums: O(1) per segment instead of a variance over a
    slice (PELT evaluates thousands of segments per histogram)."""

    model = "l2_cumulative"
    min_size = 1

    def fit(self, signal: np.ndarray) -> _CumulativeL2Cost:
        self.signal = np.asarray(signal, float).reshape(len(signal), -1)
        values = self.signal.sum(axis=1)
        self.sums = np.concatenate([[0.0], np.cumsum(values)])
        self.squares = np.concatenate([[0.0], np.cumsum(values**2)])
        return self

    def error(self, start: int, end: int) -> float:
        total = self.sums[end] - self.sums[start]
        return float(self.squares[end] - self.squares[start] - total * total / (end - start))


def _fill_holes(binary: np.ndarray) -> np.ndarray:
    """Fill enclosed background: flood the background from a padded border (OpenCV's flood
    fill is several times faster than scipy's iterative binary_fill_holes)."""
    padded = np.pad(binary.astype(np.uint8), 1)
    flood = padded.copy()
    cv2.floodFill(flood, np.zeros((padded.shape[0] + 2, padded.shape[1] + 2), np.uint8), (0, 0), 1)
    return (padded | (flood == 0))[1:-1, 1:-1].astype(bool)


def representative_colours(channel: np.ndarray, config: ColourSegmentationConfig) -> tuple[float, float, float]:
    """(background, foreground, nearest background) of one colour channel scaled to [0, 1].

    The CDF's turning points are changes of its slope, i.e. changes of the mean of the
    histogram (the CDF's derivative); PELT with the l2 cost on the histogram finds them
    exactly and in linear time, where a piecewise-linear fit of the CDF would be quadratic.
    Clusters are the stretches steeper than their neighbours. The background is the cluster
    holding most pixels (the object is the smaller part of a single-rock photo). In a channel
    where the background is blue or green (below neutral), rocks lie on the warm side of it;
    the foreground is the farthest cluster there of at least min_cluster_share. Shadow on a
    blue background pulls it towards neutral and makes a second background cluster nearer
    the rock: the nearest background is the closest sizeable cluster still clearly (by
    min_contrast) on the background's side of the foreground and still blue/green, and the threshold sits between
    it and the foreground.
    """
    bins = config.histogram_bins
    histogram = np.bincount(np.clip((channel.ravel() * bins).astype(np.int64), 0, bins - 1), minlength=bins)
    density = histogram / histogram.sum()
    pelt = ruptures.Pelt(custom_cost=_CumulativeL2Cost(), min_size=1, jump=1).fit(density.reshape(-1, 1))
    breaks = pelt.predict(pen=config.pelt_penalty)
    edges = [0, *breaks]
    segments = []
    centres = (np.arange(bins) + 0.5) / bins
    for start, stop in zip(edges[:-1], edges[1:]):
        mass = density[start:stop].sum()
        if mass > 0:
            value = float((centres[start:stop] * density[start:stop]).sum() / mass)
            segments.append((start, stop, mass, mass / (stop - start), value))
    peaks = [s for i, s in enumerate(segments)
             if (i == 0 or s[3] >= segments[i - 1][3]) and (i == len(segments) - 1 or s[3] >= segments[i + 1][3])]
    background = max(peaks, key=lambda s: s[2])
    bg = background[4]
    cool = bg < NEUTRAL - config.min_contrast
    candidates = [s for s in peaks if s is not background and s[2] >= config.min_cluster_share
                  and (not cool or s[4] > bg)]
    if not candidates:
        return bg, bg, bg
    fg = max(candidates, key=lambda s: abs(s[4] - bg))[4]
    side = np.sign(bg - fg)
    backgrounds = [s[4] for s in peaks if s[2] >= config.background_cluster_share and (s[4] - fg) * side >= config.min_contrast
                   and (not cool or s[4] < NEUTRAL - config.cool_margin)]
    near = min(backgrounds, key=lambda v: abs(v - fg)) if backgrounds else bg
    return bg, fg, near


def _to_lab01(rgb: np.ndarray) -> np.ndarray:
    """L* in [0, 100], a* and b* scaled from [-128, 127] to [0, 1]. OpenCV's 8-bit
    conversion is ten times faster than the float one, and a* and b* in unit steps are
    finer than any colour cluster."""
    lab8 = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2LAB)
    lab = lab8.astype(np.float32) * np.float32(1 / 255)
    lab[..., 0] *= 100
    return lab


def _threshold(distance: np.ndarray, background_distance: np.ndarray, config: ColourSegmentationConfig) -> np.ndarray:
    """Foreground where the distance to the foreground colour is small."""
    if config.threshold == "midpoint":
        return distance < background_distance
    # sensor noise is per pixel; a light blur keeps it from cutting thin holes into regions
    smooth = cv2.GaussianBlur(distance, (0, 0), 1.0)
    scaled = np.clip(smooth / max(float(np.percentile(smooth, 99.5)), 1e-12), 0, 1)
    otsu = cv2.threshold((scaled * 255).astype(np.uint8), 0, 255, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)[0] / 255.0
    if config.threshold == "otsu":
        return scaled <= otsu
    if config.threshold == "hysteresis":
        # seeds clearly foreground, grown through pixels up to the Otsu level
        return skimage.filters.apply_hysteresis_threshold(1 - scaled, 1 - otsu, 1 - otsu / 2)
    if config.threshold != "adaptive":
        raise ColourSegmentationError(f"unknown threshold method {config.threshold!r} (midpoint, adaptive, hysteresis, otsu)")
    # Bradley-Roth: foreground where the distance is well below its neighbourhood's mean.
    # Inside an object larger than the window the neighbourhood is the object itself and
    # the local test cannot decide; there the global (Otsu) decision stands, and it can never
    # take a pixel far above the global level.
    block = max(3, int(config.adaptive_block_fraction * max(distance.shape)) | 1)
    local_mean = cv2.boxFilter(scaled, -1, (block, block), borderType=cv2.BORDER_REFLECT)
    local = (scaled < local_mean * (1 - config.adaptive_offset)) & (scaled < min(1.0, otsu * 1.5))
    return (scaled <= otsu) | local


def segment_colour(rgb: np.ndarray, config: ColourSegmentationConfig = ColourSegmentationConfig()) -> ColourSegmentation:
    """Segment the objects in an RGB uint8 image of rocks on a blue/green background."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.size == 0:
        raise ColourSegmentationError(f"expected an (H, W, 3) RGB image, got shape {rgb.shape}")
    if rgb.dtype != np.uint8:
        raise ColourSegmentationError(f"expected uint8 RGB, got {rgb.dtype}")
    height, width = rgb.shape[:2]
    scale = min(1.0, config.max_long_side_px / max(height, width)) if config.max_long_side_px else 1.0
    work = cv2.resize(rgb, (round(width * scale), round(height * scale)), interpolation=cv2.INTER_AREA) if scale < 1 else rgb
    lab = _to_lab01(work)
    if config.chroma_blur_px > 0:
        # sensor noise spreads chroma most in dark (shadowed) pixels, enough to bury a small
        # object's cluster in the shadow's; a light blur narrows every cluster, and at a
        # step edge it leaves the halfway crossing where it was
        lab[..., 1:] = cv2.GaussianBlur(lab[..., 1:], (0, 0), config.chroma_blur_px)

    background, foreground, contrast = {}, {}, {}
    for index, name in enumerate(CHANNELS, start=1):
        _bg, fg, near = representative_colours(lab[::2, ::2, index], config)   # statistics: every 4th pixel is plenty
        background[name], foreground[name], contrast[name] = near, fg, abs(fg - near)
    best = max(contrast.values())
    if best < config.min_contrast:
        raise ColourSegmentationError(f"no object stands out from the background (best colour contrast {best:.3f})")
    channels = tuple(c for c in CHANNELS if contrast[c] >= config.channel_contrast_share * best)

    distance = np.zeros(lab.shape[:2], np.float32)
    background_distance = np.zeros_like(distance)
    for name in channels:
        values = lab[..., CHANNELS.index(name) + 1]
        distance += np.abs(values - foreground[name]) ** config.gamma
        background_distance += np.abs(values - background[name]) ** config.gamma
    binary = _threshold(distance, background_distance, config)

    if config.opening_px > 1:
        binary = cv2.morphologyEx(binary.astype(np.uint8), cv2.MORPH_OPEN,
                                  cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (config.opening_px,) * 2)).astype(bool)
    if config.closing_px > 1:
        binary = cv2.morphologyEx(binary.astype(np.uint8), cv2.MORPH_CLOSE,
                                  cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (config.closing_px,) * 2)).astype(bool)
    binary = _fill_holes(binary)

    count, labels, stats, _ = cv2.connectedComponentsWithStats(binary.astype(np.uint8), connectivity=8)
    min_area = config.min_region_share * binary.size
    keep = np.zeros(count, np.int32)
    regions = []
    h, w = binary.shape
    margin = config.border_margin_px
    for label in range(1, count):
        x, y, bw, bh, area = (int(v) for v in stats[label])
        if area < min_area:
            continue
        keep[label] = len(regions) + 1
        touches = x < margin or y < margin or x + bw > w - margin or y + bh > h - margin
        component = labels[y:y + bh, x:x + bw] == label
        disc_fill, _ = enclosing_circle(component)
        lightness = float(lab[y:y + bh, x:x + bw, 0][component].mean())
        regions.append(Region(len(regions) + 1, area, (x, y, bw, bh), bool(touches), float(disc_fill), lightness))
    labels = keep[labels]
    if scale < 1:
        labels = cv2.resize(labels, (width, height), interpolation=cv2.INTER_NEAREST)
        regions = [Region(r.label, int((labels == r.label).sum()), tuple(int(round(v / scale)) for v in r.bbox),
                          r.touches_border, r.disc_fill, r.lightness) for r in regions]
    return ColourSegmentation(labels.astype(np.int32), regions, channels, background, foreground, scale, distance)
