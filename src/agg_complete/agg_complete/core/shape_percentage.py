"""Shape percentage (SP, seed ch. 10): how much of a rock a partial observation shows. The
seed's three steps: a directional sphere of N = 1,000 evenly spread directions at the
centroid of the partial shape; a ray along each direction, counted as a hit when it meets
the partial surface; SP = hits / N. Rocks under an SP threshold (seed: 0.75) are left out of
the statistics, since their completion is a best-effort guess.

The partial surface here is the observed points, each standing for the patch of surface
around it: a ball of radius `surface_radius_m` (default: the median distance to the 6th
nearest point). A ray meets the ball of point p exactly when the angle between the ray and p -
centroid is at most asin(r / |p - centroid|) and p lies ahead, so the test is one matrix of
cosines; no mesh is needed, and none would be honest for an open, noisy patch.
"""

from __future__ import annotations

import numpy as np
from agg_core.directions import fibonacci_directions
from scipy.spatial import cKDTree

__all__ = ["DEFAULT_DIRECTIONS", "DEFAULT_SP_THRESHOLD", "passes_sp", "shape_percentage", "surface_spacing"]

DEFAULT_DIRECTIONS = 1000
DEFAULT_SP_THRESHOLD = 0.75


def surface_spacing(points: np.ndarray, neighbour: int = 6) -> float:
    """Median distance from each point to its `neighbour`-th nearest one (m): a ball that
    large around every point closes the gaps of an irregular (scanned, random) sampling."""
    points = np.asarray(points, float)
    if len(points) < 2:
        return 0.0
    k = min(neighbour, len(points) - 1)
    distances, _ = cKDTree(points).query(points, k=k + 1)
    return float(np.median(distances[:, k]))


def shape_percentage(points: np.ndarray, *, directions: int = DEFAULT_DIRECTIONS, surface_radius_m: float | None = None,
                     centroid: np.ndarray | None = None) -> float:
    """SP in [0, 1] of a partial point set (N, 3) in m; NaN for fewer than 4 points."""
    points = np.asarray(points, float).reshape(-1, 3)
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) < 4:
        return float("nan")
    centre = points.mean(axis=0) if centroid is None else np.asarray(centroid, float)
    radius = surface_spacing(points) if surface_radius_m is None else float(surface_radius_m)
    relative = points - centre
    distance = np.linalg.norm(relative, axis=1)
    ahead = distance > radius               # a point at the centre would cover every direction
    if not ahead.any():
        return float("nan")
    units = relative[ahead] / distance[ahead, None]
    cos_cover = np.cos(np.arcsin(np.clip(radius / distance[ahead], 0.0, 1.0)))
    rays = fibonacci_directions(directions)
    hit = np.zeros(len(rays), bool)
    for start in range(0, len(units), 4096):            # bounded memory for dense instances
        block = slice(start, start + 4096)
        hit |= np.any(rays @ units[block].T >= cos_cover[block][None, :], axis=1)
    return float(hit.mean())


def passes_sp(sp: float, threshold: float = DEFAULT_SP_THRESHOLD) -> bool:
    """Whether a rock's SP reaches the threshold (NaN never does)."""
    return bool(np.isfinite(sp) and sp >= threshold)
