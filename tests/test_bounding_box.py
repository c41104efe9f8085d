"""The minimum-volume box is exact: analytic solids at random rotations, hull vertices against
dense surface samples of the same solid, and no local search finds a smaller box."""

from __future__ import annotations

import numpy as np
import pytest
from agg_core.bounding_box import BoundingBoxError, _certified_axes, _exact_axes, minimum_volume_box
from scipy.optimize import minimize
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

ROTATIONS = range(4)


def _turn(points: np.ndarray, seed: int) -> np.ndarray:
    return points @ Rotation.random(random_state=seed).as_matrix().T + [0.3, -1.2, 2.0]


def _tetrahedron(edge: float) -> np.ndarray:
    return np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) * edge / (2 * np.sqrt(2))


def _octahedron(radius: float) -> np.ndarray:
    return np.concatenate([np.eye(3), -np.eye(3)]) * radius


def _cuboid(size) -> np.ndarray:
    return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * np.asarray(size) / 2


def _prism(radius: float, height: float, sides: int) -> np.ndarray:
    angle = np.arange(sides) * 2 * np.pi / sides
    ring = np.c_[radius * np.cos(angle), radius * np.sin(angle)]
    return np.concatenate([np.c_[ring, np.full(sides, z)] for z in (-height / 2, height / 2)])


# (solid's vertices, its minimum box's extents a <= b <= c), each known in closed form:
ANALYTIC = {
    # a box is its own minimum box
    "cuboid": (_cuboid([0.02, 0.05, 0.1]), [0.02, 0.05, 0.1]),
    "cube": (_cuboid([0.07] * 3), [0.07] * 3),
    # the cube whose six face diagonals are the tetrahedron's edges: edge / sqrt(2)
    "tetrahedron": (_tetrahedron(0.1633), [0.1633 / np.sqrt(2)] * 3),
    # width along u is 2 r max|u_i|; the rows (2, 2, -1)/3, (2, -1, 2)/3, (-1, 2, 2)/3 give
    # a cube of edge 4 r / 3 (64/27 r^3, against 8 r^3 axis-aligned)
    "octahedron": (_octahedron(0.1), [0.4 / 3] * 3),
    # a regular 32-gon prism: the square flush with two sides (width 2 r cos(pi / 32)) by its height
    "prism": (_prism(0.03, 0.1, 32), [0.06 * np.cos(np.pi / 32)] * 2 + [0.1]),
}


@pytest.mark.parametrize("name", ANALYTIC)
def test_the_box_of_an_analytic_solid_is_its_known_minimum_at_any_rotation(name):
    vertices, extents = ANALYTIC[name]
    for seed in ROTATIONS:
        box = minimum_volume_box(_turn(vertices, seed))
        np.testing.assert_allclose(box.extents, extents, rtol=1e-9, err_msg=f"{name}, rotation {seed}")
        np.testing.assert_allclose(box.axes @ box.axes.T, np.eye(3), atol=1e-12)
        # the box holds every point
        local = (_turn(vertices, seed) - box.center) @ box.axes.T
        assert (np.abs(local) <= box.extents / 2 + 1e-12).all()


def _surface_samples(vertices: np.ndarray, count: int, seed: int) -> np.ndarray:
    """Points spread uniformly over the surface of the convex solid with these vertices."""
    hull = ConvexHull(vertices)
    corners = vertices[hull.simplices]
    areas = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    rng = np.random.default_rng(seed)
    triangle = rng.choice(len(areas), size=count, p=areas / areas.sum())
    r1, r2 = rng.random((2, count))
    r1 = np.sqrt(r1)
    c = corners[triangle]
    return ((1 - r1)[:, None] * c[:, 0] + (r1 * (1 - r2))[:, None] * c[:, 1] + (r1 * r2)[:, None] * c[:, 2])


@pytest.mark.parametrize("name", ["tetrahedron", "octahedron", "cube", "prism"])
def test_hull_vertices_alone_give_the_box_of_the_densely_sampled_solid(name):
    vertices, _ = ANALYTIC[name]
    turned = _turn(vertices, 11)
    samples = _surface_samples(turned, 20000, seed=5)
    alone = minimum_volume_box(turned)
    # the same hull (the samples lie on it): the same box, to rounding
    together = minimum_volume_box(np.concatenate([samples, turned]))
    np.testing.assert_allclose(together.extents, alone.extents, rtol=1e-9)
    # samples alone span slightly less of each face: a box a hair smaller, never larger
    sampled = minimum_volume_box(samples)
    assert sampled.volume <= alone.volume * (1 + 1e-12)
    np.testing.assert_allclose(sampled.extents, alone.extents, rtol=0.02)


def test_an_ellipsoid_gives_its_principal_box():
    # Hadamard: the box's squared half-widths are the diagonal of R^T A R, whose product is at
    # least det A, with equality on the principal axes: the minimum box is 2p x 2q x 2r
    semi_axes = np.array([0.02, 0.05, 0.1])
    direction = np.random.default_rng(1).normal(size=(6000, 3))
    surface = direction / np.linalg.norm(direction, axis=1, keepdims=True) * semi_axes
    rotation = Rotation.random(random_state=7).as_matrix()
    box = minimum_volume_box(surface @ rotation.T)
    np.testing.assert_allclose(box.extents, 2 * semi_axes, rtol=0.01)
    assert (np.abs(np.einsum("ij,ij->i", box.axes, rotation.T)) > 0.99).all()


def _polished(points: np.ndarray, axes: np.ndarray) -> float:
    """The smallest box volume a local search over rotations finds from `axes`."""
    def volume(rotvec):
        return float(np.prod(np.ptp(points @ (Rotation.from_rotvec(rotvec).as_matrix() @ axes).T, axis=0)))

    best = volume(np.zeros(3))
    result = minimize(volume, np.zeros(3), method="Nelder-Mead",
                      options={"initial_simplex": np.vstack([np.zeros(3), np.eye(3) * 0.02]),
                               "xatol": 1e-9, "fatol": best * 1e-12, "maxiter": 600})
    return min(best, float(result.fun))


@pytest.mark.parametrize("shape", ["blob", "slab", "needle"])
def test_no_local_search_finds_a_smaller_box(shape):
    rng = np.random.default_rng({"blob": 0, "slab": 1, "needle": 2}[shape])
    scale = {"blob": [0.3, 0.5, 1.0], "slab": [1.0, 1.0, 0.05], "needle": [1.0, 0.05, 0.05]}[shape]
    for case in range(4):
        points = _turn(rng.uniform(-1, 1, (int(rng.integers(5, 60)), 3)) * scale, case)
        box = minimum_volume_box(points)
        centred = points - points.mean(axis=0)
        starts = [box.axes] + [Rotation.random(random_state=100 + case * 2 + k).as_matrix() for k in range(2)]
        found = min(_polished(centred, start) for start in starts)
        assert box.volume <= found * (1 + 1e-9), (shape, case, box.volume, found)


def test_the_vertex_subset_rounds_reach_the_whole_hull_optimum():
    # a large hull is solved on growing subsets; it must land on the direct answer
    rng = np.random.default_rng(4)
    for _ in range(3):
        direction = rng.normal(size=(300, 3))
        points = (direction / np.linalg.norm(direction, axis=1, keepdims=True) * [0.02, 0.04, 0.07]
                  * rng.uniform(0.95, 1.0, (300, 1)))          # a lumpy ellipsoid, most points on the hull
        vertices = points[ConvexHull(points).vertices]
        vertices -= vertices.mean(axis=0)
        subset_axes, rounds = _certified_axes(vertices)
        direct_axes = _exact_axes(vertices)
        assert len(vertices) > 48 and rounds >= 1
        assert np.prod(np.ptp(vertices @ subset_axes.T, axis=0)) == pytest.approx(
            np.prod(np.ptp(vertices @ direct_axes.T, axis=0)), rel=1e-12)


def test_degenerate_points_are_refused_by_name():
    flat = np.c_[np.random.default_rng(0).normal(size=(50, 2)), np.zeros(50)]
    with pytest.raises(BoundingBoxError, match="degenerate"):
        minimum_volume_box(flat)
    with pytest.raises(BoundingBoxError, match="NaN"):
        minimum_volume_box(np.full((8, 3), np.nan))
    with pytest.raises(BoundingBoxError, match="N>=4"):
        minimum_volume_box(np.zeros((3, 3)))
