"""Preparing stockpile clouds for segmentation, shared by the reconstruction (which hands
its cloud on) and the 3D segmentation (which may receive raw scans): ground removal by a
RANSAC plane (Open3D) and density normalisation by voxel thinning to a target number of
points per square metre of surface (the seed prepares its clouds at about 25,000)."""

from __future__ import annotations

import numpy as np
import open3d as o3d

from agg_core.frames import transform_points

__all__ = ["VIEWPOINT_FIELDS", "density_voxel_m", "ground_plane", "merge_point_sets", "remove_ground", "thin_to_count",
           "thin_to_density"]


def ground_plane(xyz: np.ndarray, distance_m: float, *, seed: int = 0):
    """(unit normal pointing up (+z side), offset d with n.x + d = 0, inlier count) of the
    dominant plane, or None when no plane can be fitted."""
    if len(xyz) < 3:
        return None
    o3d.utility.random.seed(seed)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(xyz, float)))
    plane, inliers = cloud.segment_plane(distance_threshold=distance_m, ransac_n=3, num_iterations=500)
    normal, d = np.asarray(plane[:3], float), float(plane[3])
    length = np.linalg.norm(normal)
    if not length > 0:         # degenerate (coincident or collinear points): no plane
        return None
    normal, d = normal / length, d / length
    if normal[2] < 0:
        normal, d = -normal, -d
    return normal, d, len(inliers)


def remove_ground(xyz: np.ndarray, distance_m: float, *, seed: int = 0, height_m: float | None = None) -> np.ndarray:
    """Mask of the points above the dominant (ground) plane; all points when the dominant
    plane is not under the cloud. `height_m` (default `distance_m`): points at most this far
    above the plane are ground too."""
    found = ground_plane(xyz, distance_m, seed=seed)
    if found is None:
        return np.ones(len(xyz), bool)
    normal, d, _ = found
    height = np.asarray(xyz) @ normal + d
    # the ground is under the pile: a plane with many points beneath it is a rock face (a
    # cloud whose ground is already gone), not the ground
    if np.mean(height < -distance_m) > 0.1:
        return np.ones(len(xyz), bool)
    return height > (distance_m if height_m is None else height_m)


def density_voxel_m(density_per_m2: float) -> float:
    """Voxel edge that leaves about `density_per_m2` points per square metre of surface."""
    return 1.0 / np.sqrt(density_per_m2)


def _one_per_voxel(xyz: np.ndarray, voxel_m: float) -> np.ndarray:
    cells = np.floor(np.asarray(xyz) / voxel_m).astype(np.int64)
    _, first = np.unique(cells, axis=0, return_index=True)
    return np.sort(first)


def thin_to_density(xyz: np.ndarray, density_per_m2: float) -> np.ndarray:
    """Sorted indices of one point per occupied voxel of edge density_voxel_m(density)."""
    return _one_per_voxel(xyz, density_voxel_m(density_per_m2))


def thin_to_count(xyz: np.ndarray, max_points: int) -> tuple[np.ndarray, float]:
    """(sorted indices of one point per voxel, the voxel edge in m) for the finest voxel
    grid, in steps of 1.2x, that leaves at most `max_points` points: a cloud over a point
    budget is thinned evenly over its surface, not cut. A cloud within the budget is kept
    whole (voxel 0)."""
    xyz = np.asarray(xyz, float)
    if len(xyz) <= max_points:
        return np.arange(len(xyz)), 0.0
    extent = np.ptp(xyz, axis=0)
    # start at half the spacing that spreads the budget over the top-down footprint
    area = max(float(np.prod(np.sort(extent)[1:])), 1e-12)
    voxel = 0.5 * np.sqrt(area / max_points)
    while True:
        kept = _one_per_voxel(xyz, voxel)
        if len(kept) <= max_points:
            return kept, voxel
        voxel *= 1.2


VIEWPOINT_FIELDS = ("vp_x", "vp_y", "vp_z")


def merge_point_sets(point_sets: list[np.ndarray], matrices: list[np.ndarray | None], *,
                     source_field: str = "sensor", viewpoints: bool = False) -> np.ndarray:
    """One cloud of several sensors' structured point arrays (fields x, y, z and any
    others), each mapped into the common frame by its 4 x 4 matrix (None: already there).
    Fields every set has with the same type are kept; `source_field` (uint16) numbers the
    set each point came from, in the order given. Points keep their order within a set.
    `viewpoints`: also each point's sensor origin in the common frame, float32 vp_x, vp_y,
    vp_z (PCL's PointWithViewpoint), what a ray-based measure needs of a merged cloud."""
    if not point_sets:
        raise ValueError("nothing to merge")
    if len(point_sets) != len(matrices):
        raise ValueError(f"{len(point_sets)} point sets but {len(matrices)} transforms")
    produced = {source_field, *(VIEWPOINT_FIELDS if viewpoints else ())}
    common = [n for n in point_sets[0].dtype.names
              if n not in produced and all(n in (p.dtype.names or ()) and p.dtype[n] == point_sets[0].dtype[n]
                                           for p in point_sets[1:])]
    missing = [axis for axis in "xyz" if axis not in common]
    if missing:
        raise ValueError(f"every set needs float fields x, y, z of one type (not common: {', '.join(missing)})")
    extra = [(n, np.float32) for n in VIEWPOINT_FIELDS] if viewpoints else []
    dtype = np.dtype([(n, point_sets[0].dtype[n]) for n in common] + [(source_field, np.uint16)] + extra)
    merged = np.zeros(sum(len(p) for p in point_sets), dtype=dtype)
    start = 0
    for index, (points, matrix) in enumerate(zip(point_sets, matrices)):
        block = merged[start:start + len(points)]
        for name in common:
            block[name] = points[name]
        if matrix is not None:
            moved = transform_points(matrix, np.stack([points[a] for a in "xyz"], axis=1))
            for column, axis in enumerate("xyz"):
                block[axis] = moved[:, column]
        block[source_field] = index
        if viewpoints:
            origin = np.zeros(3) if matrix is None else np.asarray(matrix, float)[:3, 3]
            for name, value in zip(VIEWPOINT_FIELDS, origin):
                block[name] = value
        start += len(points)
    return merged
