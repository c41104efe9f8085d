"""Ground truth stored with the data (agg_core.truth): meshes round-trip through gzipped PLY,
a folder without stored truth or of another format version is refused by name, and the
bundled UAV orbit bag carries its true surfaces, one mesh part per rock of its truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
from agg_core.truth import (
    TRUTH_FORMAT_VERSION,
    TruthError,
    read_mesh,
    read_stored_surfaces,
    write_mesh,
    write_stored_surfaces,
)

REPO = Path(__file__).resolve().parents[1]
UAV_BAG = REPO / "bags" / "sim_uav_orbit"


def _two_rocks():
    box = o3d.geometry.TriangleMesh.create_box(0.1, 0.2, 0.3)
    sphere = o3d.geometry.TriangleMesh.create_sphere(0.05, resolution=8).translate([1.0, 0.0, 0.0])
    vertices = np.concatenate([np.asarray(box.vertices), np.asarray(sphere.vertices)])
    faces = np.concatenate([np.asarray(box.triangles), np.asarray(sphere.triangles) + len(box.vertices)])
    return vertices, faces, [(7, 0, len(box.triangles)), (9, len(box.triangles), len(sphere.triangles))]


@pytest.mark.parametrize("name", ["mesh.ply", "mesh.ply.gz"])
def test_a_mesh_round_trips_at_float32(tmp_path, name):
    vertices, faces, _ = _two_rocks()
    vertices = vertices + np.pi * 1e-3
    write_mesh(tmp_path / name, vertices, faces)
    read_vertices, read_faces = read_mesh(tmp_path / name)
    np.testing.assert_array_equal(read_faces, faces)
    np.testing.assert_array_equal(read_vertices, vertices.astype(np.float32).astype(np.float64))


def test_the_same_mesh_writes_the_same_bytes(tmp_path):
    vertices, faces, _ = _two_rocks()
    write_mesh(tmp_path / "a.ply.gz", vertices, faces)
    write_mesh(tmp_path / "b.ply.gz", vertices, faces)
    assert (tmp_path / "a.ply.gz").read_bytes() == (tmp_path / "b.ply.gz").read_bytes()


def test_stored_surfaces_give_each_rock_its_own_faces(tmp_path):
    vertices, faces, rocks = _two_rocks()
    truth = write_stored_surfaces(tmp_path, {"roi_m": 1.0}, vertices, faces, rocks)
    (tmp_path / "ground_truth.json").write_text(json.dumps(truth))
    stored = read_stored_surfaces(tmp_path)
    assert stored.faces.shape == faces.shape and set(stored.rock_faces) == {7, 9}
    by_id = {rock: (v, f) for rock, v, f in stored.rock_meshes()}
    assert len(by_id[7][1]) == 12 and by_id[9][0][np.unique(by_id[9][1])][:, 0].min() > 0.9


def test_missing_or_foreign_stored_truth_is_refused_by_name(tmp_path):
    with pytest.raises(TruthError, match="no ground_truth.json"):
        read_stored_surfaces(tmp_path)
    (tmp_path / "ground_truth.json").write_text(json.dumps({"roi_m": 1.0}))
    with pytest.raises(TruthError, match="stores no surfaces.*agg sim"):
        read_stored_surfaces(tmp_path)
    vertices, faces, rocks = _two_rocks()
    truth = write_stored_surfaces(tmp_path, {}, vertices, faces, rocks)
    truth["stored_truth"]["format_version"] = TRUTH_FORMAT_VERSION + 1
    with pytest.raises(TruthError, match="format"):
        read_stored_surfaces(tmp_path, truth)
    truth["stored_truth"].update(format_version=TRUTH_FORMAT_VERSION, surface="truth/none.ply.gz")
    with pytest.raises(TruthError, match="no such truth mesh"):
        read_stored_surfaces(tmp_path, truth)
    (tmp_path / "truth" / "bad.ply.gz").write_bytes(b"not gzip")
    truth["stored_truth"]["surface"] = "truth/bad.ply.gz"
    with pytest.raises(TruthError, match="not a gzip"):
        read_stored_surfaces(tmp_path, truth)


def test_the_bundled_uav_bag_stores_every_rock_of_its_truth():
    truth = json.loads((UAV_BAG / "ground_truth.json").read_text())
    stored = read_stored_surfaces(UAV_BAG, truth)
    assert sorted(stored.rock_faces) == sorted(r["instance_id"] for r in truth["instances"])
    # each rock's part of the mesh sits where its truth pose puts it
    for instance in truth["instances"][:10]:
        first, count = stored.rock_faces[instance["instance_id"]]
        corners = stored.vertices[np.unique(stored.faces[first:first + count])]
        assert np.linalg.norm(corners.mean(axis=0) - np.asarray(instance["translation_m"])) < 0.2
    assert stored.vertices[:, 2].min() > -0.01          # nothing below the ground square
