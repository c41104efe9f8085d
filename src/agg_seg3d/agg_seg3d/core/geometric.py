"""The geometric baseline for stockpile instance segmentation (no learning): ground removed
by a RANSAC plane, then local-convexity region growing (the LCCP idea of Stein et al.,
CVPR 2014): neighbouring points join when the surface between them is convex or nearly
flat; the concave creases where two rocks touch separate them.

No maintained Python library offers convexity-based segmentation (PCL's LCCP has no
binding here), so the graph is built with a KD-tree and split with scipy's connected
components.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
from agg_core.cloudprep import remove_ground
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

__all__ = ["GeometricConfig", "GeometricSegmenter", "remove_ground"]


@dataclass(frozen=True)
class GeometricConfig:
    ground_distance_m: float = 0.01        # points within this of the ground plane are ground
    neighbours: int = 8
    max_edge_m: float = 0.03               # neighbours farther apart are not connected
    flat_angle_deg: float = 3.0            # normals this close join whatever the curvature sign
    min_convexity: float = 0.05            # else (n_i - n_j) . d must reach this (clearly convex)
    # defaults from a small grid on two dev piles (agg sim piles --count 2 --rocks 80 --seed 0)
    min_points: int = 30                   # smaller segments are left unlabelled
    normal_radius_m: float = 0.02


class GeometricSegmenter:
    name = "geometric"

    def __init__(self, config: GeometricConfig = GeometricConfig()):
        self.config = config

    def segment(self, xyz: np.ndarray) -> np.ndarray:
        """Per-point instance labels (0 ground or unlabelled, 1..N rocks) of an (N, 3) cloud in m."""
        config = self.config
        xyz = np.asarray(xyz, float)
        labels = np.zeros(len(xyz), np.int64)
        above = remove_ground(xyz, config.ground_distance_m)
        points = xyz[above]
        if len(points) < config.min_points:
            return labels
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=config.normal_radius_m, max_nn=30))
        # one orientation along the surface (propagated over a neighbour tree), then outwards
        # on the whole: a per-point rule (away from a centre, towards +z) flips normals on
        # the steep faces where two rocks meet, exactly where convexity must be judged
        try:
            cloud.orient_normals_consistent_tangent_plane(config.neighbours)
        except RuntimeError:       # qhull: coincident, collinear or coplanar-circle points, no surface
            return labels
        normals = np.asarray(cloud.normals).copy()
        anchor = np.array([*points[:, :2].mean(axis=0), points[:, 2].min() - 1.0])
        if np.mean(np.einsum("ij,ij->i", normals, points - anchor)) < 0:
            normals *= -1
        k = min(config.neighbours + 1, len(points))
        distances, neighbours = cKDTree(points).query(points, k=k)
        source = np.repeat(np.arange(len(points)), k - 1)
        target = neighbours[:, 1:].ravel()
        length = distances[:, 1:].ravel()
        offset = points[source] - points[target]
        direction = offset / np.maximum(np.linalg.norm(offset, axis=1, keepdims=True), 1e-12)
        convexity = np.einsum("ij,ij->i", normals[source] - normals[target], direction)
        similar = np.einsum("ij,ij->i", normals[source], normals[target]) > np.cos(np.radians(config.flat_angle_deg))
        keep = (length <= config.max_edge_m) & ((convexity >= config.min_convexity) | similar)
        graph = coo_matrix((np.ones(int(keep.sum())), (source[keep], target[keep])), shape=(len(points), len(points)))
        _, components = connected_components(graph, directed=False)
        sizes = np.bincount(components)
        large = sizes >= config.min_points
        relabel = np.zeros(len(sizes), np.int64)
        relabel[large] = np.arange(1, int(large.sum()) + 1)
        labels[np.nonzero(above)[0]] = relabel[components]
        return labels
