"""Conveyor three-view rig, scale references and partial-complete shape pairs."""

from __future__ import annotations

import numpy as np
import pytest
from agg_capture.core.conveyor import ConveyorRig, image_rock
from agg_capture.core.pairs import PairConfig, disk_rays, shape_pairs, split_by_shape
from agg_capture.core.particles import generate_particle
from agg_capture.core.references import BALL_LABEL, calibration_ball, marker_blocks


@pytest.fixture(scope="module")
def rock():
    return generate_particle("RR3", np.random.default_rng(4), particle_id="RR3_test")


def test_conveyor_session_calibrates_then_shows_the_rock_in_three_orientations(rock):
    session = image_rock(rock, ConveyorRig(width=320, height=240), np.random.default_rng(0), orientations=3)
    assert [c.name for c in session.cameras] == ["top", "front", "side"]
    distances = [np.linalg.norm(c.position - [0, 0, 0.04]) for c in session.cameras]
    assert len({round(d, 2) for d in distances}) == 3                       # unequal distances
    # the calibration triplet: the ball alone at the spot, seen by every camera
    assert session.calibration.kind == "calibration"
    for mask in session.calibration.masks:
        assert (mask == BALL_LABEL).sum() > 20 and not (mask == 1).any()
    assert len(session.triplets) == 3
    rotations = [t.rotation for t in session.triplets]
    assert not np.allclose(rotations[0], rotations[1])                      # re-oriented
    for triplet in session.triplets:
        assert triplet.light in ("sun", "shade")
        for mask in triplet.masks:
            assert (mask == 1).sum() > 200 and not (mask == BALL_LABEL).any()
        # the rock rests on the belt: its lowest point is at z = 0, its centroid on the spot
        placed = rock.vertices @ triplet.rotation.T + triplet.translation
        assert abs(placed[:, 2].min()) < 0.004
        assert np.linalg.norm(placed.mean(axis=0)[:2]) < 0.03
    assert session.volume_m3 == pytest.approx(rock.morphology.volume_m3)
    assert session.mass_kg == pytest.approx(rock.mass_kg)
    # the top camera's image is upright: +x to the right, +y up (the shared layout)
    top = session.cameras[0]
    assert top.rotation[:, 0] @ [1, 0, 0] > 0.95 and top.rotation[:, 1] @ [0, -1, 0] > 0.95


def test_scale_references():
    ball = calibration_ball((0.1, 0.2, 0.0286))
    vertices = ball.meshes[0][0]
    assert np.ptp(vertices[:, 0]) == pytest.approx(0.05715, rel=0.01)   # 2.25 in.
    blocks = marker_blocks((0.0, 0.0, 0.0), spacing_m=0.8)
    tops = blocks.marker_points
    assert np.linalg.norm(tops[1] - tops[0]) == pytest.approx(0.8)
    assert np.linalg.norm(tops[2] - tops[0]) == pytest.approx(0.8)
    assert np.allclose(tops[:, 2], 0.10)
    assert {m[2] for m in blocks.meshes} == {1001, 1002, 1003}


def test_disk_rays_have_constant_arc_spacing():
    rays = disk_rays(np.array([0.0, 0.0, 1.0]), np.zeros(3), 0.1, 0.01)
    ends = rays[:, :3] + rays[:, 3:] * (1.0 / rays[:, 5:6] * -1)    # intersect the z = 0 plane
    radii = np.linalg.norm(ends[:, :2], axis=1)
    outer = ends[np.isclose(radii, 0.1, atol=1e-6)]
    angles = np.sort(np.arctan2(outer[:, 1], outer[:, 0]))
    assert np.diff(angles).mean() * 0.1 == pytest.approx(0.01, rel=0.05)


def test_pairs_visibility_grows_and_stays_on_the_surface(rock):
    pairs = shape_pairs(rock, PairConfig(orientations=2), np.random.default_rng(0))
    assert len(pairs) == 2 * 7
    first = [p for p in pairs if p.orientation == 0]
    assert [p.visibility for p in first] == [3, 4, 5, 6, 7, 8, 9]
    fractions = [p.visible_fraction for p in first]
    assert fractions[0] < fractions[-1] < 1.0
    for pair in first:
        assert pair.partial.shape == (2048, 3) and pair.complete.shape == (16384, 3)
    # every partial point lies on the complete surface
    from scipy.spatial import cKDTree
    distance, _ = cKDTree(first[0].complete).query(first[0].partial)
    assert np.percentile(distance, 95) < rock.morphology.equivalent_spherical_diameter_m * 0.05


def test_split_is_by_shape():
    ids = [f"r{i}" for i in range(20)]
    split = split_by_shape(ids, np.random.default_rng(0))
    assert not set(split["test"]["shapes"]) & set(split["train"]["shapes"])
    assert set(split["train"]["shapes"]) == set(split["val"]["shapes"])
    assert not set(split["train"]["orientations"]) & set(split["val"]["orientations"])
