"""Bulk volume against the stored truth: the true surface (every rock in its final pose on
the ground, agg_core.truth) sampled on the same grid inside the same polygon as the measured
cloud, by casting rays down onto it (Open3D), so both volumes are of the same region."""

from __future__ import annotations

import numpy as np
import open3d as o3d

__all__ = ["true_volume_in_polygon"]


def true_volume_in_polygon(vertices: np.ndarray, faces: np.ndarray, polygon_xy, cell_m: float,
                           ground_z: float = 0.0) -> float:
    """The volume between the true surface and the ground plane z = ground_z inside the
    polygon (world x, y), on `cell_m` cells (each cell the surface's height at its centre)."""
    from matplotlib.path import Path as PolygonPath

    polygon = np.asarray(polygon_xy, float)
    low, high = polygon.min(axis=0), polygon.max(axis=0)
    xs = np.arange(low[0] + cell_m / 2, high[0], cell_m)
    ys = np.arange(low[1] + cell_m / 2, high[1], cell_m)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    grid = grid[PolygonPath(polygon).contains_points(grid)]
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(np.asarray(vertices, np.float32), np.asarray(faces, np.uint32))
    top = float(np.asarray(vertices)[:, 2].max()) + 1.0
    rays = np.column_stack([grid, np.full(len(grid), top), np.zeros((len(grid), 2)), -np.ones(len(grid))])
    hits = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    heights = np.where(np.isfinite(hits), top - hits - ground_z, 0.0)
    return float(heights.sum() * cell_m**2)
