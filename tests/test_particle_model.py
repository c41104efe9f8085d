"""Complete particle models from two reconstructed sides (seed ch. 6): the sides of a known
rock, one turned over and moved, stitched by robust registration, meshed and measured
against the rock's own morphology; `agg library add` puts it in a library."""

from __future__ import annotations

import json

import numpy as np
import open3d as o3d
import pytest
from agg_capture.core.particles import generate_library
from agg_core.errors import ExitCode
from agg_recon3d.core.particle_model import build_particle_model, mutual_feature_matches
from scipy.spatial.transform import Rotation


@pytest.fixture(scope="module")
def rock_sides():
    particle = generate_library({"RR3": 1}, seed=4)[0]
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(particle.vertices),
                                     o3d.utility.Vector3iVector(particle.faces))
    mesh.compute_triangle_normals()
    o3d.utility.random.seed(0)
    cloud = mesh.sample_points_uniformly(30_000, use_triangle_normal=True)
    points, normals = np.asarray(cloud.points), np.asarray(cloud.normals)
    rng = np.random.default_rng(0)
    top = points[normals[:, 2] > -0.3] + rng.normal(0, 3e-4, (int((normals[:, 2] > -0.3).sum()), 3))
    bottom = points[normals[:, 2] < 0.3]
    # turned over and put down elsewhere for the second reconstruction
    turned = Rotation.from_euler("xz", [180, 40], degrees=True).as_matrix()
    bottom = bottom @ turned.T + [0.3, -0.1, 0.02] + rng.normal(0, 3e-4, bottom.shape)
    return particle, top, bottom


def test_two_sides_stitch_into_a_closed_measured_model(rock_sides):
    particle, top, bottom = rock_sides
    model = build_particle_model([top, bottom])
    assert model.ok, model.message
    # Bounds from the spread `tools/spread_particle_stitch.py` measures over the sides' sampling
    # seeds 0-7 (this fixture is seed 0), each with numpy at X86_V3 (AVX2) and at X86_V2 (SSE4.2,
    # another vector width), 2026-12-21: ICP fitness 0.838-0.843, inlier RMSE 0.91-0.99 mm,
    # volume +0.29 to +0.40%, ESD +0.10 to +0.13%, longest dimension -0.23 to -1.16%. A stitch
    # on a wrong, turned pose (what a single RANSAC run gave for 2 of the 8 seeds, and an
    # AVX-512 machine for seed 0) has fitness 0.43-0.55, RMSE 1.65-1.73 mm, volume +2.7 to
    # +10.7% or the longest dimension 13-15% off: each bound sits between the two
    assert model.fitness[1] > 0.75 and model.rmse_m[1] < 1.25e-3
    truth = particle.morphology
    assert model.morphology.volume_m3 == pytest.approx(truth.volume_m3, rel=0.015)
    assert model.morphology.equivalent_spherical_diameter_m == pytest.approx(truth.equivalent_spherical_diameter_m,
                                                                             rel=0.005)
    assert model.morphology.longest_dimension_m == pytest.approx(truth.longest_dimension_m, rel=0.03)


def test_sides_that_cannot_make_a_model_say_why(rock_sides):
    _, top, _ = rock_sides
    assert "at least two" in build_particle_model([top]).message
    rng = np.random.default_rng(1)
    unrelated = rng.uniform(-0.05, 0.05, (3000, 3)) + [1.0, 0, 0]
    failed = build_particle_model([top, unrelated])
    assert not failed.ok and "did not register" in failed.message
    assert "points" in build_particle_model([top, top[:10]]).message


def test_library_add_puts_the_model_beside_the_simulated_rocks(harness, tmp_path, rock_sides):
    _, top, bottom = rock_sides
    paths = []
    for name, side in (("top", top), ("bottom", bottom)):
        paths.append(tmp_path / f"{name}.ply")
        o3d.io.write_point_cloud(str(paths[-1]), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(side)))
    library = tmp_path / "library"
    code, output = harness.run_agg("library", "add", "--library", str(library), "--id", "quarry_001", "--sides",
                                   *map(str, paths), "--category", "RR3")
    assert code == ExitCode.OK, output
    entry = json.loads((library / "library.json").read_text())["particles"][0]
    assert entry["particle_id"] == "quarry_001" and entry["source"] == "scanned" and entry["mass_kg"] > 0
    assert (library / "quarry_001.ply").is_file()
    code, output = harness.run_agg("library", "add", "--library", str(library), "--id", "quarry_001", "--sides",
                                   *map(str, paths))
    assert code == ExitCode.USAGE and "exists" in output
    code, output = harness.run_agg("library", "list", "--library", str(library))
    assert code == 0 and "quarry_001" in output and "scanned" in output


def test_feature_matches_are_mutual_nearest_neighbours():
    rng = np.random.default_rng(2)
    target = rng.normal(size=(200, 33))
    order = rng.permutation(200)
    source = target[order] + rng.normal(scale=1e-3, size=(200, 33))
    # a source feature far from everything matches nothing mutually once a closer one claims its partner
    source = np.concatenate([source, target[:1] + 0.5])
    matches = mutual_feature_matches(source, target)
    assert len(matches) == 200
    assert (matches[:, 1] == order[matches[:, 0]]).all()
