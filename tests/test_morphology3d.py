"""3D morphology on analytic shapes: sphericity, dimensions, rotation invariance."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
from agg_core.morphology3d import (
    MorphologyError,
    mesh_volume,
    minimum_volume_box,
    morphology_of_mesh,
    morphology_of_points,
)
from scipy.spatial.transform import Rotation


def _mesh(mesh: o3d.geometry.TriangleMesh):
    return np.asarray(mesh.vertices), np.asarray(mesh.triangles)


def _rotate(vertices, seed):
    return Rotation.random(random_state=seed).apply(vertices) + np.array([0.3, -1.2, 2.0])


def test_sphere():
    # resolution 20 (762 vertices): a finer UV sphere makes the exact box slow (every
    # orientation nearly optimal: 17 s at 1,742 vertices); the inscribed polyhedron holds
    # 1.02% less volume than the sphere (measured), so ESD and volume allow for that
    vertices, faces = _mesh(o3d.geometry.TriangleMesh.create_sphere(radius=0.1, resolution=20))
    result = morphology_of_mesh(vertices, faces)
    assert result.sphericity == pytest.approx(1.0, abs=0.002)
    assert result.equivalent_spherical_diameter_m == pytest.approx(0.2, rel=0.005)
    assert result.volume_m3 == pytest.approx(4 / 3 * np.pi * 0.1**3, rel=0.015)
    assert result.flat_elongated_ratio == pytest.approx(1.0, abs=0.01)


def test_cube_and_tetrahedron_sphericity():
    cube = morphology_of_mesh(*_mesh(o3d.geometry.TriangleMesh.create_box(0.2, 0.2, 0.2)))
    assert cube.sphericity == pytest.approx(0.806, abs=0.001)
    assert cube.volume_m3 == pytest.approx(0.008, rel=1e-9)
    tetra = morphology_of_mesh(*_mesh(o3d.geometry.TriangleMesh.create_tetrahedron(radius=0.1)))
    assert tetra.sphericity == pytest.approx(0.671, abs=0.001)


@pytest.mark.parametrize("seed", range(5))
def test_box_dimensions_exact_under_rotation(seed):
    vertices, faces = _mesh(o3d.geometry.TriangleMesh.create_box(0.05, 0.12, 0.3))
    result = morphology_of_mesh(_rotate(vertices, seed), faces)
    assert result.shortest_dimension_m == pytest.approx(0.05, rel=0.005)
    assert result.intermediate_dimension_m == pytest.approx(0.12, rel=0.005)
    assert result.longest_dimension_m == pytest.approx(0.3, rel=0.005)
    assert result.flat_elongated_ratio == pytest.approx(6.0, rel=0.01)


def test_rotated_rock_gives_the_same_answers():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(400, 3)) * [0.05, 0.08, 0.15]
    hull = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)).compute_convex_hull()[0]
    vertices, faces = _mesh(hull)
    base = morphology_of_mesh(vertices, faces)
    for seed in range(3):
        turned = morphology_of_mesh(_rotate(vertices, seed), faces)
        for key in ("volume_m3", "surface_area_m2", "sphericity"):
            assert getattr(turned, key) == pytest.approx(getattr(base, key), rel=1e-9), key
        for key in ("shortest_dimension_m", "intermediate_dimension_m", "longest_dimension_m"):
            assert getattr(turned, key) == pytest.approx(getattr(base, key), rel=0.005), key


def test_box_of_points_matches_ellipsoid_axes():
    rng = np.random.default_rng(1)
    direction = rng.normal(size=(20000, 3))
    surface = direction / np.linalg.norm(direction, axis=1, keepdims=True) * [0.02, 0.05, 0.1]
    box = minimum_volume_box(_rotate(surface, 7))
    np.testing.assert_allclose(box.extents, [0.04, 0.1, 0.2], rtol=0.01)
    assert np.allclose(box.axes @ box.axes.T, np.eye(3), atol=1e-9)


@pytest.mark.parametrize("method,tolerance", [("convex_hull", 0.01), ("poisson", 0.03)])
def test_point_cloud_surface_methods(method, tolerance):
    # an ellipsoid, not a sphere: on a sphere every box orientation is nearly optimal, the
    # exact box's slowest case (minutes for 8,000 surface points), and no rock is one
    semi_axes = np.array([0.1, 0.06, 0.03])
    ellipsoid = o3d.geometry.TriangleMesh.create_sphere(radius=1.0, resolution=60)
    ellipsoid.vertices = o3d.utility.Vector3dVector(np.asarray(ellipsoid.vertices) * semi_axes)
    o3d.utility.random.seed(0)                          # Open3D's sampler draws from its own generator
    points = np.asarray(ellipsoid.sample_points_uniformly(8000).points)
    result = morphology_of_points(points, surface_method=method)
    assert result.volume_m3 == pytest.approx(4 / 3 * np.pi * np.prod(semi_axes), rel=tolerance)
    np.testing.assert_allclose([result.shortest_dimension_m, result.intermediate_dimension_m,
                                result.longest_dimension_m], 2 * semi_axes[::-1], rtol=0.01)
    assert result.surface_method.startswith(method)


def test_a_collapsed_sliver_leaves_the_surface_closed():
    from agg_core.morphology3d import is_closed, merged_mesh_arrays

    sphere = o3d.geometry.TriangleMesh.create_sphere(radius=0.1, resolution=10)
    vertices, faces = np.asarray(sphere.vertices).copy(), np.asarray(sphere.triangles).copy()
    vertices[faces[50][1]] = vertices[faces[50][0]]         # two corners at one place, as Poisson leaves them
    sphere.vertices = o3d.utility.Vector3dVector(vertices)
    volume = mesh_volume(vertices, faces)
    merged_vertices, merged_faces = merged_mesh_arrays(sphere)
    assert len(merged_vertices) == len(vertices) - 1 and len(merged_faces) == len(faces) - 2
    assert is_closed(merged_faces) and not is_closed(faces[~np.isin(np.arange(len(faces)), [50])])
    assert mesh_volume(merged_vertices, merged_faces) == pytest.approx(volume, rel=1e-9)


def test_bad_inputs_are_named():
    vertices, faces = _mesh(o3d.geometry.TriangleMesh.create_box())
    with pytest.raises(MorphologyError, match="not closed"):
        morphology_of_mesh(vertices, faces[:-1])
    with pytest.raises(MorphologyError, match="degenerate"):
        minimum_volume_box(np.c_[np.random.default_rng(0).normal(size=(50, 2)), np.zeros(50)])
    with pytest.raises(MorphologyError, match="at least 10"):
        morphology_of_points(np.zeros((3, 3)))
    with pytest.raises(MorphologyError, match="NaN"):
        morphology_of_mesh(np.full_like(vertices, np.nan), faces)
