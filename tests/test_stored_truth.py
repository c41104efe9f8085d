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


def test_a_turntable_dataset_carries_each_rocks_mesh_and_morphology(harness, tmp_path):
    """`agg sim turntable` stores what `agg eval particles` measures against: the rock's mesh
    (re-measured, it gives the stored morphology), both sides' photos, masks and cameras."""
    import cv2
    from agg_core.morphology3d import morphology_of_mesh
    from agg_eval.cli.particles import load_side

    code, output = harness.run_agg("sim", "turntable", "--out", str(tmp_path / "tt"), "--rocks", "1", "--views", "3",
                                   "--width", "160", "--height", "120", "--quiet")
    assert code == 0, output
    (rock,) = sorted((tmp_path / "tt").glob("rock_*"))
    truth = json.loads((rock / "truth.json").read_text())
    assert truth["stored_truth"] == {"format_version": TRUTH_FORMAT_VERSION, "mesh": "truth/rock.ply.gz"}
    measured = morphology_of_mesh(*read_mesh(rock / truth["stored_truth"]["mesh"]))
    # the mesh is stored at float32: its volume within float32's relative precision, 1e-7
    assert measured.volume_m3 == pytest.approx(truth["morphology"]["volume_m3"], rel=1e-5)
    assert [side["side"] for side in truth["sides"]] == [0, 1]
    for side in truth["sides"]:
        views = load_side(rock, side)
        assert len(views) == 3 and all(v.rgb.shape == (120, 160, 3) and v.mask.any() for v in views)
        mask = cv2.imread(str(rock / "side0" / "masks" / f"{side['cameras'][0]['name']}.png"), cv2.IMREAD_GRAYSCALE)
        assert set(np.unique(mask)) <= {0, 255}
    (rock / "side1" / "masks" / f"{truth['sides'][1]['cameras'][2]['name']}.png").unlink()
    code, output = harness.run_agg("eval", "particles", "--dataset", str(tmp_path / "tt"))
    assert code == 2 and "masks" in output and "missing or unreadable" in output, output
    code, output = harness.run_agg("eval", "particles", "--dataset", str(tmp_path))
    assert code == 2 and "no rock_*/truth.json" in output and "agg sim turntable" in output, output


def test_an_orbit_dataset_stores_the_rock_surfaces_it_is_evaluated_against(harness, tmp_path):
    """`agg sim orbits --capture-seeds` writes each orbit's rocks in their final poses beside
    its photos; `agg eval recon` / `eval stockpile --orbits` read them, and an orbit made
    before stored truth is refused with the command that remakes it."""
    from agg_eval.recon import load_orbit

    code, output = harness.run_agg("sim", "orbits", "--out", str(tmp_path / "orbits"), "--capture-seeds", "3",
                                   "--images", "2", "--width", "160", "--height", "120", "--rocks", "12", "--quiet",
                                   timeout_s=600)
    assert code == 0, output
    folder = tmp_path / "orbits" / "orbit_003"
    views, truth = load_orbit(folder, jpeg_quality=95)
    assert len(views) == 2 and truth["capture_seed"] == 3
    surfaces = read_stored_surfaces(folder, truth)
    assert sorted(surfaces.rock_faces) == sorted(int(i["instance_id"]) for i in truth["instances"])
    lossless, _ = load_orbit(folder)
    assert not np.array_equal(lossless[0].rgb, views[0].rgb)        # JPEG-decoded, as the bag delivers them
    del truth["stored_truth"]
    (folder / "truth.json").write_text(json.dumps(truth))
    code, output = harness.run_agg("eval", "recon", "--dataset", str(tmp_path / "orbits"))
    assert code == 2 and "stores no surfaces" in output and "agg sim" in output, output
    code, output = harness.run_agg("eval", "recon", "--dataset", str(tmp_path / "orbits"),
                                   "--max-free-space-violations", "0,1,0")
    assert code == 2 and "given twice" in output, output
    code, output = harness.run_agg("eval", "recon", "--dataset", str(tmp_path / "orbits"), "--sfm-threads", "0")
    assert code == 2 and "--sfm-threads 0: threads=0: -1 (every core) or a positive count" in output, output
