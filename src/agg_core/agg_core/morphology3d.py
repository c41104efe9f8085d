"""3D morphology of particles (dissertation ch. 6 and 10), one implementation for all.

Indices, all SI:
    volume V (m^3) and surface area A (m^2) of a closed surface;
    ESD = (6 V / pi)^(1/3), the diameter of the sphere of equal volume;
    a <= b <= c, edges of the minimum-volume bounding box (principal dimensions);
    3D FER = c / a;
    Wadell sphericity = (36 pi V^2)^(1/3) / A (1 for a sphere, 0.806 cube, 0.671 tetrahedron).

Meshes are measured directly (they must be closed). Point clouds are first given a surface:
`surface_method="convex_hull"` (exact for convex particles, overestimates concave ones) or
`"poisson"` (screened Poisson reconstruction, the seed's choice for dense complete clouds,
falling back to the hull when the result is not watertight); the result states the method
used.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import ConvexHull

from agg_core.bounding_box import BoundingBoxError, OrientedBox
from agg_core.bounding_box import minimum_volume_box as exact_minimum_volume_box
from agg_core.errors import AggError

__all__ = [
    "COMPARED_INDICES",
    "Morphology3D",
    "MorphologyError",
    "OrientedBox",
    "mesh_surface_area",
    "mesh_volume",
    "minimum_volume_box",
    "morphology_of_mesh",
    "merged_mesh_arrays",
    "poisson_mesh",
    "morphology_of_points",
    "percentage_errors",
]


class MorphologyError(AggError, ValueError):
    """Input that has no well-defined 3D morphology (open mesh, degenerate, too few points)."""


@dataclass(frozen=True)
class Morphology3D:
    volume_m3: float
    surface_area_m2: float
    equivalent_spherical_diameter_m: float
    shortest_dimension_m: float
    intermediate_dimension_m: float
    longest_dimension_m: float
    flat_elongated_ratio: float
    sphericity: float
    surface_method: str = "mesh"

    def as_dict(self) -> dict:
        return asdict(self)


def _check_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 4:
        raise MorphologyError(f"vertices must be (N>=4, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) < 4:
        raise MorphologyError(f"faces must be (M>=4, 3) triangles, got {faces.shape}")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MorphologyError("faces index vertices that do not exist")
    if not np.isfinite(vertices).all():
        raise MorphologyError("vertices contain NaN or Inf")
    return vertices, faces


def mesh_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume (m^3) of a closed, consistently oriented triangle mesh (divergence
    theorem); the absolute value, so inward-facing orientation is accepted."""
    vertices, faces = _check_mesh(vertices, faces)
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return float(abs(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0)


def mesh_surface_area(vertices: np.ndarray, faces: np.ndarray) -> float:
    vertices, faces = _check_mesh(vertices, faces)
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return float(np.linalg.norm(np.cross(b - a, c - a), axis=1).sum() / 2.0)


def is_closed(faces: np.ndarray) -> bool:
    """Every edge shared by exactly two faces (a closed 2-manifold surface)."""
    faces = np.asarray(faces, dtype=np.int64)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(len(counts)) and bool((counts == 2).all())


def minimum_volume_box(points: np.ndarray) -> OrientedBox:
    """Minimum-volume oriented bounding box of points (m), exact on their convex hull
    (`agg_core.bounding_box`); bad input raises MorphologyError like the rest of this module.

    points: (N, 3) float, N >= 4, not all coplanar.
    """
    try:
        return exact_minimum_volume_box(points)
    except BoundingBoxError as error:
        raise MorphologyError(str(error)) from None


def _indices(volume: float, area: float, box: OrientedBox, method: str) -> Morphology3D:
    if volume <= 0 or area <= 0:
        raise MorphologyError(f"surface encloses no volume (V={volume:g} m^3, A={area:g} m^2)")
    a, b, c = (float(x) for x in box.extents)
    return Morphology3D(
        volume_m3=volume, surface_area_m2=area,
        equivalent_spherical_diameter_m=float((6.0 * volume / np.pi) ** (1.0 / 3.0)),
        shortest_dimension_m=a, intermediate_dimension_m=b, longest_dimension_m=c,
        flat_elongated_ratio=c / a if a > 0 else float("inf"),
        sphericity=float((36.0 * np.pi * volume**2) ** (1.0 / 3.0) / area),
        surface_method=method)


def morphology_of_mesh(vertices: np.ndarray, faces: np.ndarray) -> Morphology3D:
    """Morphology of a closed triangle mesh. vertices: (N, 3) m; faces: (M, 3) int."""
    vertices, faces = _check_mesh(vertices, faces)
    if not is_closed(faces):
        raise MorphologyError("mesh is not closed (some edges are not shared by exactly two faces)")
    return _indices(mesh_volume(vertices, faces), mesh_surface_area(vertices, faces),
                    minimum_volume_box(vertices), "mesh")


def morphology_of_points(points: np.ndarray, *, surface_method: str = "convex_hull",
                         poisson_depth: int = 7) -> Morphology3D:
    """Morphology of a particle's (complete) point cloud. points: (N, 3) m."""
    points = np.asarray(points, dtype=np.float64)
    points = points[np.isfinite(points).all(axis=1)] if points.ndim == 2 else points
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 10:
        raise MorphologyError(f"need at least 10 finite (x, y, z) points, got {points.shape}")
    box = minimum_volume_box(points)
    if surface_method == "poisson":
        mesh = poisson_mesh(points, poisson_depth)
        if mesh is not None:
            vertices, faces = mesh
            return _indices(mesh_volume(vertices, faces), mesh_surface_area(vertices, faces), box, "poisson")
        surface_method = "convex_hull"
        method_used = "convex_hull (poisson not watertight)"
    elif surface_method == "convex_hull":
        method_used = "convex_hull"
    else:
        raise MorphologyError(f"unknown surface_method {surface_method!r} (convex_hull or poisson)")
    hull = ConvexHull(points)
    return _indices(float(hull.volume), float(hull.area), box, method_used)


def poisson_mesh(points: np.ndarray, depth: int, *, scale: float = 1.1) -> tuple[np.ndarray, np.ndarray] | None:
    """Screened Poisson surface (Open3D) of a closed particle cloud, normals oriented outwards
    from the centroid; None unless the result is a closed mesh. `scale`: the octree cube
    over the cloud's bounding cube (a surface that reaches the cube is cut open there)."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    spacing = float(np.mean(cloud.compute_nearest_neighbor_distance()))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=spacing * 4, max_nn=30))
    # orient normals outwards from the centroid: particles are star-shaped enough for this
    centroid = points.mean(axis=0)
    normals = np.asarray(cloud.normals)
    flip = np.einsum("ij,ij->i", normals, points - centroid) < 0
    normals[flip] *= -1
    cloud.normals = o3d.utility.Vector3dVector(normals)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=depth, scale=scale)
    vertices, faces = merged_mesh_arrays(mesh)
    # closed edge-manifold is what the volume integral needs; Open3D's is_watertight also
    # demands no self-intersection, which Poisson's near-degenerate triangles often fail
    if len(faces) < 4 or not is_closed(faces):
        return None
    return vertices, faces


def merged_mesh_arrays(mesh) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of an Open3D mesh (cleaned in place) with coincident vertices merged, then the
    triangles that merging collapsed (a vertex twice) dropped. In the other order a sliver
    whose two corners sit at one place survives as a triangle with a repeated vertex and the
    closed surface reads as open (a fresh-clone CI run lost a Poisson sphere that way)."""
    mesh.remove_duplicated_vertices()
    mesh.remove_degenerate_triangles()
    return np.asarray(mesh.vertices), np.asarray(mesh.triangles)


# The indices the completion and stockpile validations compare (seed ch. 9 and 10).
COMPARED_INDICES = ("equivalent_spherical_diameter_m", "shortest_dimension_m", "intermediate_dimension_m",
                    "longest_dimension_m", "flat_elongated_ratio", "surface_area_m2", "volume_m3")


def percentage_errors(estimate: Morphology3D, truth: Morphology3D,
                      indices: tuple[str, ...] = COMPARED_INDICES) -> dict[str, float]:
    """Signed percentage error of each index, 100 (estimate / truth - 1): the terms of the
    seed's MAPE (their mean absolute value) and MPE (their mean)."""
    return {name: 100.0 * (float(getattr(estimate, name)) / float(getattr(truth, name)) - 1.0) for name in indices}
