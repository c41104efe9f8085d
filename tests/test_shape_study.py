"""`agg study shape2d3d`: multi-view 2D shape indices against the 3D ones (seed ch. 6.3) on
shapes whose answers are known."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import open3d as o3d
import pytest
from agg_recon3d.core.shape_study import (
    StudyConfig,
    StudyError,
    resting_pose,
    study_particle,
    summarise_study,
)

SEMI_AXES = np.array([0.02, 0.03, 0.06])         # a/2, b/2, c/2 (m): b/a 1.5, c/b 2, c/a 3


def _ellipsoid(semi_axes=SEMI_AXES, angles=(0.3, 0.7, 1.1), resolution=24, roughness=0.003):
    """A tilted ellipsoid mesh, its surface roughened a little (radially, seeded): exactly
    symmetric hulls are the exact box's slow case (agg_core.bounding_box), rocks are not."""
    mesh = o3d.geometry.TriangleMesh.create_sphere(1.0, resolution=resolution)
    unit = np.asarray(mesh.vertices)
    unit = unit * (1 + roughness * np.random.default_rng(resolution).standard_normal((len(unit), 1)))
    rotation = o3d.geometry.get_rotation_matrix_from_xyz(angles)
    return unit * semi_axes @ rotation.T, np.asarray(mesh.triangles)


def _agg(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "agg_tools.cli.main", *map(str, args)], capture_output=True, text=True,
                          timeout=300)


def test_a_rock_rests_on_its_shortest_axis_with_its_longest_along_x():
    vertices, _ = _ellipsoid()
    extents = np.ptp(resting_pose(vertices), axis=0)
    assert extents == pytest.approx(2 * SEMI_AXES[::-1], rel=0.03)


def test_an_ellipsoid_shows_its_axis_ratios_in_the_views_along_its_axes():
    vertices, faces = _ellipsoid()
    # level views: along c (azimuth 0) the b x a ellipse, along b (azimuth 90) the c x a one; the top: c x b
    shapes = study_particle("ellipsoid", "test", vertices, faces, StudyConfig(side_views=4, elevation_deg=0.0))
    assert shapes.views == ["side_000", "side_090", "side_180", "side_270", "top"]
    assert shapes.fer_3d == pytest.approx(3.0, rel=0.03)
    assert (shapes.elongation_3d, shapes.flatness_3d) == pytest.approx((2.0, 1.5), rel=0.03)
    assert shapes.fer_2d == pytest.approx([1.5, 3.0, 1.5, 3.0, 2.0], rel=0.03)
    row = shapes.row()
    assert row["fer_2d_mean"] == pytest.approx(2.25, rel=0.03)     # over the side views only
    assert (row["fer_2d_min"], row["fer_2d_max"], row["fer_2d_top"]) == pytest.approx((1.5, 3.0, 2.0), rel=0.03)
    assert row["fer_2d_cov"] == pytest.approx(0.75 / 2.25, rel=0.05)


def test_a_sphere_is_round_from_every_side():
    vertices, faces = _ellipsoid(np.array([0.03, 0.03, 0.03]), resolution=14)
    shapes = study_particle("ball", "test", vertices, faces, StudyConfig(side_views=6))
    assert min(shapes.circularity_2d) > 0.95 and max(shapes.fer_2d) < 1.05
    assert shapes.sphericity_3d > 0.98


def test_the_summary_compares_2d_with_3d_over_the_rocks():
    rocks = []
    for k, semi_axes in enumerate(([0.02, 0.03, 0.06], [0.025, 0.03, 0.04], [0.02, 0.04, 0.05], [0.028, 0.032, 0.036])):
        vertices, faces = _ellipsoid(np.array(semi_axes), angles=(0.2 * k, 0.5, 0.1 * k), resolution=12)
        rocks.append(study_particle(f"r{k}", "test", vertices, faces, StudyConfig(side_views=6)))
    summary = summarise_study(rocks)
    assert summary.particles == 4 and summary.views == 7
    assert summary.fer_3d_above_2d_share == 1.0          # the seed: 3D FER above the mean 2D FER, always
    assert summary.fer_pearson > 0.8                      # ... and it grows with it on ellipsoids
    assert summary.fer_factor > 1.0
    with pytest.raises(StudyError, match="no particles"):
        summarise_study([])


def test_a_config_with_no_view_is_refused():
    with pytest.raises(StudyError, match="no view"):
        StudyConfig(side_views=0, top_view=False)
    with pytest.raises(StudyError, match="elevation"):
        StudyConfig(elevation_deg=90)


def _write_library(folder, rocks, *, store_morphology=True):
    folder.mkdir(parents=True)
    entries = []
    for particle_id, semi_axes in rocks:
        vertices, faces = _ellipsoid(np.array(semi_axes), resolution=12)
        mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(faces))
        o3d.io.write_triangle_mesh(str(folder / f"{particle_id}.ply"), mesh)
        entry = {"particle_id": particle_id, "category": "RR3"}
        if store_morphology:
            from agg_core.morphology3d import morphology_of_mesh

            entry["morphology"] = morphology_of_mesh(vertices, faces).as_dict()
        entries.append(entry)
    (folder / "library.json").write_text(json.dumps({"particles": entries}))


def test_the_command_writes_the_page_figures_and_table(tmp_path):
    library = tmp_path / "library"
    _write_library(library, [("a", [0.02, 0.03, 0.06]), ("b", [0.025, 0.03, 0.04]), ("c", [0.02, 0.04, 0.05])])
    out = tmp_path / "study"
    done = _agg("study", "shape2d3d", "--library", library, "--out", out, "--views", "6", "--quiet")
    assert done.returncode == 0, done.stderr
    printed = done.stdout
    assert "3 rocks" in printed and "Pearson r" in printed and "index.html" in printed
    for name in ("index.html", "fer_2d_3d.png", "roundness_2d_3d.png", "fer_ratios.png", "scatter.png", "rocks.csv"):
        assert (out / name).stat().st_size > 0
    study = json.loads((out / "study.json").read_text())
    assert [r["particle_id"] for r in study["rocks"]] == ["a", "b", "c"]
    assert study["rocks"][0]["fer_3d"] == pytest.approx(3.0, rel=0.05)
    assert len(study["rocks"][0]["fer_2d"]) == 7
    assert (out / "rocks.csv").read_text().splitlines()[0].startswith("particle_id,category,shortest_m")


def test_a_library_without_stored_morphology_is_measured_and_bad_libraries_are_named(tmp_path):
    library = tmp_path / "measured"
    _write_library(library, [("a", [0.02, 0.03, 0.06]), ("b", [0.028, 0.032, 0.036]), ("c", [0.02, 0.04, 0.05])],
                   store_morphology=False)
    done = _agg("study", "shape2d3d", "--library", library, "--out", tmp_path / "s", "--views", "4", "--quiet")
    assert done.returncode == 0, done.stderr
    missing = _agg("study", "shape2d3d", "--library", tmp_path / "nowhere", "--quiet")
    assert missing.returncode != 0 and "no library.json" in missing.stderr
    (library / "b.ply").unlink()
    broken = _agg("study", "shape2d3d", "--library", library, "--quiet")
    assert broken.returncode != 0
    error = broken.stderr
    assert "particles[1] (b): no mesh" in error and "b.ply" in error
