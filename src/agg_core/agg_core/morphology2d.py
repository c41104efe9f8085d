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

__all__ = ["Ellipsoid", "Morphology2D", "MorphologyError2D", "ellipsoid_from_silhouette", "enclosing_circle",
           "feret_diameters",
           "morphology_of_mask"]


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


def enclosing_circle(mask: np.ndarray) -> tuple[float, float]:
    """(disc fill, diameter in px) of a mask's minimum enclosing circle: the pixel centres'
    circle widened by half a pixel; disc fill = area / that circle's area (1 for a disc).
    Calibration balls are told from rocks by it, and a ball partly hidden keeps its outline."""
    points = cv2.findNonZero(np.asarray(mask, np.uint8))
    if points is None:
        return 0.0, 0.0
    (_, _), radius = cv2.minEnclosingCircle(points)
    return float(np.count_nonzero(mask) / (np.pi * (radius + 0.5) ** 2)), float(2 * radius + 1)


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


@dataclass(frozen=True)
class Ellipsoid:
    """Semi-axes a <= b <= c (m) of the ellipsoid a silhouette stands for, its volume, and
    whether the assumed 3D FER was rejected (the silhouette is flatter than it)."""

    a: float
    b: float
    c: float
    volume_m3: float
    fer_rejected: bool

    def mass_kg(self, specific_gravity: float = 2.65) -> float:
        return self.volume_m3 * specific_gravity * 1000.0


def ellipsoid_from_silhouette(feret_max_m: float, feret_min_m: float, fer_3d: float) -> Ellipsoid:
    """The seed's four steps (ch. 5, volume/weight estimation):
    1. the silhouette is the ellipse with axes L_max and L_min;
    2. L_max is the ellipsoid's longest dimension, 2c (the longest dimension is assumed visible);
    3. with the user's 3D FER = c / a: if the 2D FER exceeds it, the shortest dimension is in
       view, the 3D FER is rejected and 2a = 2b = L_min; otherwise the hidden dimension is
       the shortest, 2b = L_min and a = c / FER_3D;
    4. V = 4/3 pi a b c."""
    if not fer_3d >= 1.0:
        raise MorphologyError2D(f"3D FER must be at least 1, got {fer_3d}")
    if not (feret_max_m >= feret_min_m > 0):
        raise MorphologyError2D(f"need L_max >= L_min > 0, got {feret_max_m}, {feret_min_m}")
    c = feret_max_m / 2
    rejected = feret_max_m / feret_min_m > fer_3d
    if rejected:
        a = b = feret_min_m / 2
    else:
        b = feret_min_m / 2
        a = c / fer_3d
    return Ellipsoid(a, b, c, 4.0 / 3.0 * np.pi * a * b * c, bool(rejected))
