"""2D morphology of particle silhouettes (dissertation ch. 5 and 6), one implementation for all.

Indices of one binary silhouette, in metres after scaling by `scale_m_per_px` (pixels when
the scale is 1):
    area A (pixel count), perimeter P (contour), ESD = 2 sqrt(A / pi);
    L_max, the longest Feret (caliper) diameter over all directions;
    L_min, the Feret diameter perpendicular to L_max (the seed's definition, not the
    minimum caliper width over all directions);
    2D FER = L_max / L_min; circularity = 4 pi A / P^2 (1 for a disc).

Feret diameters are taken on the convex hull of the silhouette's pixel squares (corners, not
centres), so a one-pixel line is one pixel wide and a w x h rectangle measures w x h.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from agg_core.errors import AggError

__all__ = ["Morphology2D", "MorphologyError2D", "feret_diameters", "morphology_of_mask"]


class MorphologyError2D(AggError, ValueError):
    """A silhouette with no well-defined 2D morphology (empty)."""


@dataclass(frozen=True)
class Morphology2D:
    scale_m_per_px: float
    area_m2: float
    perimeter_m: float
    equivalent_diameter_m: float
    feret_max_m: float
    feret_min_m: float
    flat_elongated_ratio: float
    circularity: float
    orientation_rad: float      # direction of L_max: image x axis towards image y axis

    def as_dict(self) -> dict:
        return asdict(self)


def _pixel_corners(mask: np.ndarray) -> np.ndarray:
    """Corners of the boundary pixels' squares, (N, 2) as (x, y)."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    centres = np.concatenate([c.reshape(-1, 2) for c in contours]).astype(float)
    offsets = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    return (centres[:, None, :] + offsets[None]).reshape(-1, 2)


def feret_diameters(points: np.ndarray) -> tuple[float, float, float]:
    """(L_max, L_min perpendicular to L_max, direction of L_max in rad) of a 2D point set."""
    points = np.asarray(points, np.float32).reshape(-1, 2)
    if len(points) >= 3:
        points = cv2.convexHull(points).reshape(-1, 2)       # calipers touch only hull vertices
    points = points.astype(float)
    differences = points[:, None, :] - points[None, :, :]
    distances = np.einsum("ijk,ijk->ij", differences, differences)
    i, j = np.unravel_index(int(np.argmax(distances)), distances.shape)
    direction = points[j] - points[i]
    length = float(np.linalg.norm(direction))
    if length == 0:
        return 0.0, 0.0, 0.0
    direction /= length
    normal = np.array([-direction[1], direction[0]])
    width = float(np.ptp(points @ normal))
    angle = float(np.arctan2(direction[1], direction[0]))
    angle = (angle + np.pi / 2) % np.pi - np.pi / 2          # a line has no sign: (-pi/2, pi/2]
    return length, width, angle


def morphology_of_mask(mask: np.ndarray, scale_m_per_px: float = 1.0) -> Morphology2D:
    """2D morphology of the foreground of `mask` (bool or 0/1; all foreground pixels count
    as one particle, holes included in the contour but not the area)."""
    mask = np.asarray(mask).astype(bool)
    area_px = int(mask.sum())
    if area_px == 0:
        raise MorphologyError2D("empty silhouette: no foreground pixels")
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    # the pixel-centre contour of a digital shape is a staircase; a light polygon
    # approximation gives the perimeter of the shape it samples (a disc's is 2 pi r)
    perimeter_px = sum(cv2.arcLength(cv2.approxPolyDP(c, 0.7, True), True) for c in contours)
    perimeter_px = max(perimeter_px, 2 * np.sqrt(np.pi * area_px))   # never beat a disc
    # contour through pixel centres is half a pixel inside the pixel edges all round
    perimeter_px += np.pi
    feret_max, feret_min, angle = feret_diameters(_pixel_corners(mask))
    s = float(scale_m_per_px)
    return Morphology2D(
        scale_m_per_px=s, area_m2=area_px * s * s, perimeter_m=perimeter_px * s,
        equivalent_diameter_m=float(2 * np.sqrt(area_px / np.pi) * s), feret_max_m=feret_max * s, feret_min_m=feret_min * s,
        flat_elongated_ratio=feret_max / feret_min if feret_min > 0 else float("nan"),
        circularity=float(min(1.0, 4 * np.pi * area_px / perimeter_px**2)), orientation_rad=angle)
