"""Particle library: procedural crushed rocks, imported meshes, shape statistics."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
from agg_capture.core.particles import (
    CATEGORIES,
    LOD_FACES,
    MeshError,
    generate_library,
    generate_particle,
    library_summary,
    load_particle_mesh,
)
from agg_core.morphology3d import is_closed, morphology_of_mesh


@pytest.fixture(scope="module")
def library():
    return generate_library({"RR3": 8, "RR4": 8}, seed=11)


def test_rocks_are_watertight_angular_and_in_their_category(library):
    for rock in library:
        category = CATEGORIES[rock.category]
        m = rock.morphology
        assert is_closed(rock.faces)
        assert category.fer_min <= m.flat_elongated_ratio <= category.fer_max
        assert 0.70 <= m.sphericity <= 0.85
        assert category.min_size_m <= m.intermediate_dimension_m <= category.max_size_m
        assert np.allclose(rock.vertices.mean(axis=0), 0.0, atol=1e-9)  # centred at the vertex centroid
        assert rock.mass_kg == pytest.approx(m.volume_m3 * 2650.0)
        assert len(rock.faces) <= LOD_FACES[0] and set(rock.lods) and min(rock.lods) <= LOD_FACES[-1]
        for faces in rock.lods:
            assert is_closed(rock.lods[faces][1])


def _sharp_edges(vertices, faces, degrees=25.0) -> int:
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(faces)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    pairs = owner[order].reshape(-1, 2)  # closed mesh: every edge has exactly two faces
    cosines = np.einsum("ij,ij->i", normals[pairs[:, 0]], normals[pairs[:, 1]])
    return int((cosines < np.cos(np.radians(degrees))).sum())


def test_rocks_are_angular_not_blobs(library):
    """Crushed rocks have sharp fracture edges and some concavity; a smooth blob has neither."""
    blob = o3d.geometry.TriangleMesh.create_sphere(radius=0.05, resolution=20)
    assert _sharp_edges(np.asarray(blob.vertices), np.asarray(blob.triangles)) == 0
    for rock in library:
        assert _sharp_edges(rock.vertices, rock.faces) >= 15, rock.particle_id
        mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(rock.vertices), o3d.utility.Vector3iVector(rock.faces))
        assert rock.morphology.volume_m3 < mesh.compute_convex_hull()[0].get_volume()


def test_generation_is_deterministic_and_stable_to_growth():
    a = generate_library({"RR3": 2}, seed=5)
    b = generate_library({"RR3": 3}, seed=5)
    np.testing.assert_array_equal(a[1].vertices, b[1].vertices)
    c = generate_library({"RR3": 2}, seed=6)
    assert not np.array_equal(a[0].vertices, c[0].vertices)


def test_library_summary_sits_in_the_seed_ranges(library):
    rows = {row["category"]: row for row in library_summary(library)}
    for name in ("RR3", "RR4"):
        row = rows[name]
        assert row["seed_fer_min"] <= row["fer_min"] and row["fer_max"] <= row["seed_fer_max"]
        assert abs(row["fer_median"] - row["seed_fer_median"]) < 0.3


def test_import_real_mesh(tmp_path):
    rock = generate_particle("RR3", np.random.default_rng(0))
    path = tmp_path / "scan.ply"
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(rock.vertices * 1000 + 50.0),
                                     o3d.utility.Vector3iVector(rock.faces))
    o3d.io.write_triangle_mesh(str(path), mesh)
    with pytest.raises(MeshError, match="wrong units"):
        load_particle_mesh(path)
    loaded = load_particle_mesh(path, scale=0.001)
    assert np.allclose(loaded.vertices.mean(axis=0), 0.0, atol=1e-9)
    assert loaded.morphology.volume_m3 == pytest.approx(morphology_of_mesh(rock.vertices, rock.faces).volume_m3, rel=1e-4)


@pytest.mark.parametrize("make,reason", [
    (lambda m: m.remove_triangles_by_index([0, 1]), "not watertight"),
    (lambda m: m.scale(1e-6, center=(0, 0, 0)), "degenerate"),
])
def test_bad_meshes_are_named(tmp_path, make, reason):
    mesh = o3d.geometry.TriangleMesh.create_sphere(radius=0.1)
    make(mesh)
    path = tmp_path / "bad.stl"
    mesh.compute_triangle_normals()
    o3d.io.write_triangle_mesh(str(path), mesh)
    with pytest.raises(MeshError, match=reason) as error:
        load_particle_mesh(path)
    assert "bad.stl" in str(error.value)


def test_missing_or_unknown_files(tmp_path):
    with pytest.raises(MeshError, match="no such mesh file"):
        load_particle_mesh(tmp_path / "none.obj")
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(MeshError, match="unsupported mesh format"):
        load_particle_mesh(tmp_path / "x.txt")
