"""Colour segmentation (agg_segment2d) and three-view reconstruction (agg_recon3d) cores."""

from __future__ import annotations

import numpy as np
import pytest
from agg_capture.core.conveyor import ConveyorRig, image_rock
from agg_capture.core.particles import generate_particle
from agg_core.sync import StampPairer
from agg_recon3d.core.three_view import (
    BallCalibration,
    ThreeViewConfig,
    ThreeViewError,
    design_matrix,
    reconstruct,
    resolution_correction,
)
from agg_recon3d.core.three_view_rig import ThreeViewRig, triplet_overlay
from agg_segment2d.core.colour import ColourSegmentationConfig, ColourSegmentationError, representative_colours, segment_colour

VIEWS = ("top", "front", "side")


@pytest.fixture(scope="module")
def session():
    rock = generate_particle("RR3", np.random.default_rng(7), particle_id="RR3_test")
    return image_rock(rock, ConveyorRig(width=480, height=360), np.random.default_rng(3))


def _iou(a, b):
    return np.logical_and(a, b).sum() / np.logical_or(a, b).sum()


# --- colour segmentation ------------------------------------------------------------------
def test_representative_colours_find_both_clusters_of_a_channel():
    rng = np.random.default_rng(0)
    channel = np.concatenate([rng.normal(0.35, 0.01, 80_000), rng.normal(0.55, 0.01, 20_000)]).clip(0, 1)
    background, foreground, nearest = representative_colours(channel, ColourSegmentationConfig())
    assert background == pytest.approx(0.35, abs=0.01)
    assert foreground == pytest.approx(0.55, abs=0.01)
    # a second (shadowed) background cluster between them becomes the nearest background
    channel = np.concatenate([channel, rng.normal(0.43, 0.01, 30_000).clip(0, 1)])
    _, foreground, nearest = representative_colours(channel, ColourSegmentationConfig())
    assert foreground == pytest.approx(0.55, abs=0.01) and nearest == pytest.approx(0.43, abs=0.01)


def test_segmentation_matches_the_true_masks_in_sun_and_shade(session):
    lights = set()
    for triplet in [session.calibration, *session.triplets]:
        target = 1000 if triplet.kind == "calibration" else 1
        for rgb, truth in zip(triplet.rgb, triplet.masks):
            segmentation = segment_colour(rgb)
            assert "b" in segmentation.channels            # a grey rock on blue: the contrast is in b*
            best = max(_iou(segmentation.mask(r.label), truth == target) for r in segmentation.regions)
            assert best > 0.95, (triplet.kind, triplet.light, best)
        lights.add(triplet.light)
    assert lights == {"sun", "shade"}


def test_segmentation_flags_regions_cut_by_the_border(session):
    rgb = session.triplets[0].rgb[0]
    truth = session.triplets[0].masks[0] == 1
    columns = np.nonzero(truth.any(axis=0))[0]
    cut = rgb[:, (columns.min() + columns.max()) // 2:]       # the rock's left half is out of frame
    segmentation = segment_colour(np.ascontiguousarray(cut))
    assert any(r.touches_border for r in segmentation.regions)


def test_segmentation_refuses_what_it_cannot_segment():
    with pytest.raises(ColourSegmentationError, match="stands out"):
        segment_colour(np.full((120, 160, 3), (30, 60, 160), np.uint8))
    with pytest.raises(ColourSegmentationError, match="RGB"):
        segment_colour(np.zeros((10, 10), np.uint8))
    with pytest.raises(ColourSegmentationError, match="uint8"):
        segment_colour(np.zeros((10, 10, 3), np.float32))


# --- three-view reconstruction on exact silhouettes -----------------------------------------
def _orthographic_silhouettes(inside, extent_m: float, px_per_m: float, axes=None):
    """Silhouettes of an implicit solid `inside(x, y, z)` in the default layout."""
    n = int(extent_m * px_per_m)
    coordinates = (np.arange(n) + 0.5) / px_per_m - extent_m / 2
    x, y, z = np.meshgrid(coordinates, coordinates, coordinates, indexing="ij")
    solid = inside(x, y, z)
    pad = 10
    top = np.pad(solid.any(axis=2).T[::-1, :], pad)           # rows -y, columns +x
    front = np.pad(solid.any(axis=1).T[::-1, :], pad)         # rows -z, columns +x
    side = np.pad(solid.any(axis=0).T[::-1, :], pad)          # rows -z, columns +y
    return {"top": top, "front": front, "side": side}


def test_design_matrix_is_the_seeds_for_the_seeds_layout():
    seed_layout = {"top": ("+z", "+x"), "front": ("+x", "+y"), "side": ("+z", "+y")}
    expected = np.array([[0, 0, 1], [1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 1, 0]])
    np.testing.assert_array_equal(design_matrix(seed_layout), expected)
    with pytest.raises(ThreeViewError, match="exactly two"):
        design_matrix({"top": ("+x", "+y"), "front": ("+x", "+y"), "side": ("+y", "+z")})


def test_resolution_correction_matches_the_seeds_example():
    # seed: ball radius 25 px, rock seven times the ball: c2 = 0.90
    assert resolution_correction(7.0, 25.0) == pytest.approx(0.90, abs=0.005)
    assert resolution_correction(1.0, 25.0) == pytest.approx(1.0)


def test_box_volume_and_hand_measurement_from_exact_silhouettes():
    px_per_m = 2000.0
    box = _orthographic_silhouettes(lambda x, y, z: (abs(x) < 0.06) & (abs(y) < 0.04) & (abs(z) < 0.025), 0.16, px_per_m)
    ball = _orthographic_silhouettes(lambda x, y, z: x**2 + y**2 + z**2 < 0.01905**2, 0.05, px_per_m)
    config = ThreeViewConfig(resolution_correction=False, systematic_correction=1.0)
    result = reconstruct(box, BallCalibration(ball), config)
    assert result.dimensions_m == pytest.approx([0.12, 0.08, 0.05], rel=0.01)
    assert result.orthogonality_residual_m < 1e-3
    # a box is its own three-view hull; the ball's hull is the Steinmetz tricylinder
    # (1.119 x the sphere), and the volume is the voxel ratio to it, as in the seed
    true = 0.12 * 0.08 * 0.05
    assert result.raw_volume_m3 == pytest.approx(true / (8 * (2 - np.sqrt(2)) / (4 / 3 * np.pi)), rel=0.03)
    assert result.cuboid_volume_m3 == pytest.approx(true, rel=0.03)
    assert result.morphology.longest_dimension_m == pytest.approx(0.12, rel=0.03)
    assert [c.name for c in result.corrections] == ["systematic"]
    seeded = reconstruct(box, BallCalibration(ball))
    assert [c.name for c in seeded.corrections] == ["systematic", "resolution"]
    assert seeded.corrections[0].factor == 0.954
    assert seeded.volume_m3 == pytest.approx(seeded.raw_volume_m3 * 0.954 * seeded.corrections[1].factor)


def test_views_at_other_scales_are_calibrated_by_their_ball():
    px_per_m = 2000.0
    solid = lambda x, y, z: (x / 0.07) ** 2 + (y / 0.05) ** 2 + (z / 0.03) ** 2 < 1  # noqa: E731
    near = _orthographic_silhouettes(solid, 0.16, px_per_m)
    ball = _orthographic_silhouettes(lambda x, y, z: x**2 + y**2 + z**2 < 0.01905**2, 0.05, px_per_m)
    reference = reconstruct(near, BallCalibration(ball))
    zoomed, zoomed_ball = dict(near), dict(ball)
    import cv2

    for view in ("front",):                                     # the front camera is 1.5x closer
        zoomed[view] = cv2.resize(near[view].astype(np.uint8), None, fx=1.5, fy=1.5, interpolation=cv2.INTER_NEAREST) > 0
        zoomed_ball[view] = cv2.resize(ball[view].astype(np.uint8), None, fx=1.5, fy=1.5, interpolation=cv2.INTER_NEAREST) > 0
    scaled = reconstruct(zoomed, BallCalibration(zoomed_ball))
    assert scaled.volume_m3 == pytest.approx(reference.volume_m3, rel=0.03)
    assert scaled.scale_m_per_px["front"] == pytest.approx(scaled.scale_m_per_px["top"] / 1.5, rel=0.02)


# --- the rig session ------------------------------------------------------------------------
def test_rig_calibrates_then_measures_each_orientation(session):
    rig = ThreeViewRig()
    with pytest.raises(ThreeViewError, match="no calibration"):
        rig.analyse(dict(zip(VIEWS, session.triplets[0].rgb)))
    outcome = rig.analyse(dict(zip(VIEWS, session.calibration.rgb)))
    assert outcome.kind == "calibration" and rig.calibration is not None
    for triplet in session.triplets:
        outcome = rig.analyse(dict(zip(VIEWS, triplet.rgb)))
        assert outcome.kind == "measurement"
        result = outcome.result
        assert result.calibration_source == "calibration_triplet"
        assert result.volume_m3 == pytest.approx(session.volume_m3, rel=0.25)
        assert result.mass_kg == pytest.approx(result.volume_m3 * 2650)
        assert result.cuboid_volume_m3 > result.volume_m3            # the hand method overestimates
        overlay = triplet_overlay(dict(zip(VIEWS, triplet.rgb)), outcome, height_px=120)
        assert overlay.shape == (120, 3 * 160, 3)


def test_rig_names_the_view_at_fault(session):
    rig = ThreeViewRig()
    rig.analyse(dict(zip(VIEWS, session.calibration.rgb)))
    images = dict(zip(VIEWS, session.triplets[0].rgb))
    with pytest.raises(ThreeViewError, match="side: view missing"):
        rig.analyse({k: v for k, v in images.items() if k != "side"})
    blank = dict(images, front=np.full_like(images["front"], (30, 60, 160)))
    with pytest.raises(ThreeViewError) as failure:
        rig.analyse(blank)
    assert failure.value.view == "front"
    truth = session.triplets[0].masks[2] == 1
    columns = np.nonzero(truth.any(axis=0))[0]
    cut = dict(images, side=np.ascontiguousarray(images["side"][:, (columns.min() + columns.max()) // 2:]))
    with pytest.raises(ThreeViewError, match="side: rock cut by the image border"):
        rig.analyse(cut)


# --- stamp pairing --------------------------------------------------------------------------
def test_pairer_completes_expires_and_reports_late_frames():
    pairer = StampPairer(list(VIEWS), tolerance_ns=10, timeout_ns=100)
    assert not pairer.add("top", 0, 1).complete
    assert not pairer.add("side", 4, 2).complete
    events = pairer.add("front", -3, 3)
    assert [sorted(g.frames) for g in events.complete] == [sorted(VIEWS)]
    pairer.add("top", 200, 4)
    pairer.add("front", 203, 5)
    events = pairer.add("top", 400, 6)                             # 'side' never came for 200
    assert [g.missing(VIEWS) for g in events.expired] == [["side"]]
    assert pairer.add("side", 150, 7).late == [("side", 150, 7)]
    assert pairer.add("top", 401, 8).duplicate == [("top", 401, 8)]
    assert [g.stamp_ns for g in pairer.flush().expired] == [400]
