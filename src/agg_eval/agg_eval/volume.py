"""Bulk volume against the stored truth: the true surface (every rock in its final pose on
the ground, agg_core.truth) sampled on the same grid inside the same polygon as the measured
cloud, by casting rays down onto it (Open3D), so both volumes are of the same region."""

from __future__ import annotations

import numpy as np

__all__ = ["ROI_MARGIN_M", "square", "true_volume_in_polygon", "volume_against_truth"]

#: the region a pile's bulk volume is scored in: the truth's ROI square grown by this on each side
ROI_MARGIN_M = 0.2


def square(half: float) -> list[tuple[float, float]]:
    """The square of half-side `half` (m) around the world origin, as polygon vertices."""
    return [(-half, -half), (half, -half), (half, half), (-half, half)]


def true_volume_in_polygon(vertices: np.ndarray, faces: np.ndarray, polygon_xy, cell_m: float,
                           ground_z: float = 0.0) -> float:
    """The volume between the true surface and the ground plane z = ground_z inside the
    polygon (world x, y), on `cell_m` cells (each cell the surface's height at its centre)."""
    import open3d as o3d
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


#: the bases a cloud's volume is scored over: through the square's edge, or the ground plane
TRUTH_BASES = ("polygon", "plane")


def volume_against_truth(xyz_world: np.ndarray, vertices: np.ndarray, faces: np.ndarray, roi_m: float, *,
                         margin_m: float = ROI_MARGIN_M, cell_m: float = 0.01, cell_height: str = "mean",
                         viewpoints: np.ndarray | None = None, base: str = "polygon"):
    """A reconstructed cloud's bulk volume (world frame, agg_core.volume with the base through
    the square's edge, or `base` "plane": the ground plane, RANSAC over the whole square,
    the pile counted inside it) inside the truth's ROI square grown by `margin_m`, against the
    true surface's on the same grid: (PileVolume, true m^3, error %)."""
    from agg_core.volume import pile_volume

    if base not in TRUTH_BASES:
        raise ValueError(f"base {base!r}: one of {', '.join(TRUTH_BASES)}")
    polygon = square(roi_m / 2 + margin_m)
    measured = pile_volume(xyz_world, base=base, polygon_xy=polygon, cell_m=cell_m, cell_height=cell_height,
                           viewpoints=viewpoints)
    true = true_volume_in_polygon(vertices, faces, polygon, cell_m)
    return measured, true, 100.0 * (measured.volume_m3 / true - 1)
