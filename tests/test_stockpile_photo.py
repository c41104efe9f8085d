"""Stockpile photos without ROS: the ball scale (or a flagged one), per-rock morphology and
ellipsoid volume, border exclusion, gradations per photo and per run, the distance U-Net's
targets and decoding, its tiny training and resume, and the gradation report."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest
from agg_core.morphology2d import ellipsoid_from_silhouette
from agg_segment2d.core.instances import BALL, ROCK, Instances
from agg_segment2d.core.stockpile_photo import (
    SCALE_BALL,
    SCALE_CAMERA_DISTANCE,
    SCALE_NONE,
    SCALE_PARAMETER,
    PhotoConfig,
    RunGradation,
    analyse_photo,
    find_ball,
)
from agg_segment2d.models.unet import (
    UNetConfig,
    UNetSegmenter,
    convex_fill_rocks,
    decode_instances,
    instance_targets,
    merge_unseparated,
    smooth_outlines,
)

BALL_PX = 40          # ball diameter in the synthetic photo


class FixedSegmenter:
    """A segmenter returning given instances: the measurement logic tested on its own."""

    name = "fixed"

    def __init__(self, instances: Instances):
        self.instances = instances

    def segment(self, rgb):
        return self.instances


def _photo(ball: bool = True):
    """Grey ground, two ellipse rocks (one cut by the right border) and a blue ball."""
    rgb = np.full((300, 400, 3), 120, np.uint8)
    labels = np.zeros((300, 400), np.int32)
    cv2.ellipse(labels, (120, 150), (60, 30), 0, 0, 360, 1, -1)           # L_max 120 px, L_min 60 px
    cv2.ellipse(labels, (390, 80), (40, 25), 0, 0, 360, 2, -1)            # cut by the border
    rgb[labels == 1] = (170, 160, 150)
    rgb[labels == 2] = (160, 150, 140)
    classes = [ROCK, ROCK]
    if ball:
        cv2.circle(labels, (280, 220), BALL_PX // 2, 3, -1)
        rgb[labels == 3] = (30, 70, 200)
        classes.append(BALL)
    return rgb, Instances(labels, np.ones(len(classes)), np.array(classes))


def test_the_ball_gives_the_scale_and_rocks_their_size_volume_and_mass():
    rgb, instances = _photo()
    config = PhotoConfig(ball_diameter_m=0.05715, fer_3d=2.0, specific_gravity=2.65)
    analysis = analyse_photo(rgb, FixedSegmenter(instances), config)
    assert analysis.scale.source == SCALE_BALL and analysis.ball.source == "model"
    assert analysis.scale.m_per_px == pytest.approx(0.05715 / BALL_PX, rel=0.04)
    rock = next(r for r in analysis.rocks if not r.touches_border)
    m_per_px = analysis.scale.m_per_px
    assert rock.morphology.feret_max_m == pytest.approx(121 * m_per_px, rel=0.03)
    assert rock.morphology.feret_min_m == pytest.approx(61 * m_per_px, rel=0.05)
    expected = ellipsoid_from_silhouette(rock.morphology.feret_max_m, rock.morphology.feret_min_m, 2.0)
    assert rock.ellipsoid.volume_m3 == pytest.approx(expected.volume_m3)
    assert not rock.ellipsoid.fer_rejected                      # 2D FER 2.0 is not above the 3D FER
    # the border rock is measured but left out of the statistics
    assert [r.touches_border for r in analysis.rocks] == [False, True]
    esd = analysis.gradations["equivalent_diameter_m"]
    assert esd.sample_size == 1 and esd.rejected == 1 and esd.filters == ["touches_border=false"]
    mass = analysis.gradations["mass_kg"]
    assert mass.weighting == "mass" and mass.weights.sum() == pytest.approx(expected.volume_m3 * 2650)


def test_without_a_ball_the_scale_comes_from_a_parameter_or_the_camera_or_is_absent():
    rgb, instances = _photo(ball=False)
    segmenter = FixedSegmenter(instances)
    none = analyse_photo(rgb, segmenter, PhotoConfig())
    assert none.scale.source == SCALE_NONE and none.scale.m_per_px == 0 and "no calibration ball" in none.scale.detail
    assert all(r.morphology is None for r in none.rocks) and none.gradations == {}
    given = analyse_photo(rgb, segmenter, PhotoConfig(scale_m_per_px=0.001))
    assert given.scale.source == SCALE_PARAMETER and given.scale.m_per_px == 0.001
    camera = analyse_photo(rgb, segmenter, PhotoConfig(focal_px=800.0, distance_m=2.0))
    assert camera.scale.source == SCALE_CAMERA_DISTANCE and camera.scale.m_per_px == pytest.approx(2.0 / 800)


def test_the_colour_fallback_finds_a_round_blue_ball_but_not_a_blue_block_or_the_sky():
    rgb, instances = _photo()
    rocks_only = Instances(np.where(instances.labels == 3, 0, instances.labels), np.ones(2), np.array([ROCK, ROCK]))
    rgb[:30] = (90, 140, 230)                                    # blue sky along the top border
    rgb[240:280, 40:80] = (30, 60, 200)                          # a blue marker block: square
    ball, why = find_ball(rgb, rocks_only)
    assert ball is not None and ball.source == "colour", why
    assert ball.diameter_px == pytest.approx(BALL_PX, rel=0.05)
    cy, cx = np.argwhere(ball.mask).mean(axis=0)
    assert (cx, cy) == pytest.approx((280, 220), abs=1.5)
    rgb[labels_of(instances) == 3] = 120                         # paint the ball out: the block is no ball
    ball, why = find_ball(rgb, rocks_only)
    assert ball is None and "not round" in why


def labels_of(instances: Instances) -> np.ndarray:
    return instances.labels


def test_run_gradation_accumulates_photos():
    rgb, instances = _photo()
    run = RunGradation()
    for _ in range(3):
        analysis = analyse_photo(rgb, FixedSegmenter(instances))
        run.add(analysis, exclude_border=True, specific_gravity=2.65)
    assert run.photos == 3 and run.gradations["equivalent_diameter_m"].sample_size == 3
    summary = run.summaries()["equivalent_diameter_m"]
    assert summary.count == 3 and summary.std == pytest.approx(0, abs=1e-12)


def test_a_photo_run_undistorts_with_its_camera_and_accumulates_the_run():
    from types import SimpleNamespace

    from agg_segment2d.core.stockpile_photo import PhotoRun

    rgb, instances = _photo()
    run = PhotoRun(FixedSegmenter(instances))
    plain = run.analyse(rgb)
    assert plain.notes == [] and plain.run_gradations["equivalent_diameter_m"].sample_size == 1
    assert plain.labels.dtype == np.uint16 and plain.overlay.shape == rgb.shape
    k = np.array([[400.0, 0, 200], [0, 400.0, 150], [0, 0, 1]])
    barrel = SimpleNamespace(width=400, height=300, k=k, distortion=np.array([-0.3, 0.0, 0.0, 0.0, 0.0]))
    undistorted = run.analyse(rgb, barrel)
    assert not np.array_equal(undistorted.rgb, rgb)                     # the lens undone before measuring
    assert undistorted.run_gradations["equivalent_diameter_m"].sample_size == 2
    other_size = SimpleNamespace(width=640, height=480, k=k, distortion=barrel.distortion)
    assert np.array_equal(run.analyse(rgb, other_size).rgb, rgb)       # another camera's: not applied
    bare, bare_instances = _photo(ball=False)
    no_ball = PhotoRun(FixedSegmenter(bare_instances)).analyse(bare)
    assert no_ball.run_gradations == {} and "no calibration ball" in no_ball.notes[0]


def test_instances_decode_back_from_perfect_unet_outputs():
    rng = np.random.default_rng(2)
    labels = np.zeros((200, 260), np.int32)
    # rocks on a jittered grid, neighbours touching and overlapping a little, as in a pile
    for label, (y, x) in enumerate(((y, x) for y in range(25, 200, 34) for x in range(25, 260, 34)), start=1):
        centre = (int(x + rng.integers(-4, 5)), int(y + rng.integers(-4, 5)))
        cv2.circle(labels, centre, int(rng.integers(15, 20)), label, -1)
    cv2.circle(labels, (40, 170), 12, 1000, -1)                      # the ball
    labels = labels.astype(np.int64)
    classes, boundary, distance = instance_targets(labels)
    assert set(np.unique(classes)) == {0, 1, 2} and distance.max() == pytest.approx(1.0)

    def logit(p):
        p = np.clip(p, 1e-4, 1 - 1e-4)
        return np.log(p / (1 - p))

    outputs = np.concatenate([np.stack([(classes == k) * 8.0 - 4 for k in range(3)]), logit(boundary)[None],
                              logit(distance)[None]])
    decoded = decode_instances(outputs, UNetConfig())
    assert (decoded.classes == BALL).sum() == 1
    from agg_core.instance_metrics import label_iou_matrix, score_instances

    truth = np.where(labels == 1000, 0, labels)
    scores = score_instances(label_iou_matrix(decoded.rocks().labels, truth)[0])
    assert scores.completeness > 0.95 and scores.precision > 0.9


def _perfect_outputs(labels: np.ndarray) -> np.ndarray:
    """The logits a perfect U-Net would give for an instance label image."""
    classes, boundary, distance = instance_targets(labels)

    def logit(p):
        p = np.clip(p, 1e-4, 1 - 1e-4)
        return np.log(p / (1 - p))

    return np.concatenate([np.stack([(classes == k) * 8.0 - 4 for k in range(3)]), logit(boundary)[None],
                           logit(distance)[None]]).astype(np.float32)


def _touching_rocks(shape, spacing, seed):
    """Discs on a jittered grid, neighbours touching and overlapping a little, as in a pile."""
    rng = np.random.default_rng(seed)
    labels = np.zeros(shape, np.int32)
    grid = ((y, x) for y in range(spacing, shape[0], spacing) for x in range(spacing, shape[1], spacing))
    for label, (y, x) in enumerate(grid, start=1):
        jitter = rng.integers(-spacing // 8, spacing // 8 + 1, 2)
        cv2.circle(labels, (int(x + jitter[0]), int(y + jitter[1])), int(spacing * rng.uniform(0.5, 0.6)), label, -1)
    return labels


def test_doubtful_rocks_are_dropped_but_a_doubtful_ball_is_kept():
    labels = np.zeros((120, 200), np.int32)
    cv2.circle(labels, (40, 60), 25, 1, -1)       # a confident rock
    cv2.circle(labels, (110, 60), 25, 2, -1)      # a doubtful one
    cv2.circle(labels, (170, 60), 15, 1000, -1)   # a doubtful ball
    labels = labels.astype(np.int64)
    outputs = _perfect_outputs(labels)
    doubtful = (labels == 2) | (labels == 1000)
    # the background logit that gives it probability 0.3 there: foreground probability 0.7
    background = np.log(0.3 / 0.7) + np.logaddexp(outputs[1], outputs[2])
    outputs[0] = np.where(doubtful, background, outputs[0])
    decoded = decode_instances(outputs, UNetConfig(seed_h=0.3))
    assert decoded.rocks().count == 1 and (decoded.classes == BALL).sum() == 1
    assert np.all(decoded.scores >= 0.69)
    kept = decode_instances(outputs, UNetConfig(seed_h=0.3, min_score=0.5))
    assert kept.rocks().count == 2


def test_grow_px_grows_rocks_into_the_background_but_not_into_each_other_or_the_ball():
    labels = np.zeros((120, 220), np.int32)
    cv2.circle(labels, (40, 60), 20, 1, -1)        # a rock on its own
    cv2.circle(labels, (100, 60), 20, 2, -1)       # two touching rocks
    cv2.circle(labels, (140, 60), 20, 3, -1)
    cv2.circle(labels, (190, 60), 15, 1000, -1)    # the ball, beside the third rock
    labels = labels.astype(np.int64)
    outputs = _perfect_outputs(labels)
    as_decoded = decode_instances(outputs, UNetConfig(seed_h=0.3))
    grown = decode_instances(outputs, UNetConfig(seed_h=0.3, grow_px=2))
    assert grown.count == as_decoded.count == 4 and np.array_equal(grown.classes, as_decoded.classes)
    ball = grown.labels == 1 + int(np.flatnonzero(grown.classes == BALL)[0])
    assert np.array_equal(ball, as_decoded.labels == 1 + int(np.flatnonzero(as_decoded.classes == BALL)[0]))
    for rock in np.flatnonzero(grown.classes == 1) + 1:
        before, after = (as_decoded.labels == rock), (grown.labels == rock)
        assert (before & ~after).sum() == 0                       # nothing taken away
        assert after.sum() > before.sum()                         # grown ...
        assert not (after & ~before & (as_decoded.labels > 0)).any()   # ... into the background only
    lone = grown.labels[60, 40]
    # a disc of radius r grown by 2 px: radius r + 2 (within a pixel of rasterisation)
    radius_before = np.sqrt((as_decoded.labels == lone).sum() / np.pi)
    assert np.sqrt((grown.labels == lone).sum() / np.pi) == pytest.approx(radius_before + 2, abs=0.6)


def test_convex_fill_fills_a_rocks_notches_with_background_only():
    """A rock with a notch cut into it (the ragged edge a network gives) is filled out to its
    hull where the notch is background; the neighbour lying in the other notch and the ball
    keep every pixel; a convex rock is all but left as it is."""
    labels = np.zeros((100, 200), np.int32)
    cv2.circle(labels, (50, 50), 30, 1, -1)
    labels[40:60, 60:81] = 0                       # a notch of background at the rock's right
    cv2.rectangle(labels, (20, 40), (35, 60), 2, -1)   # a neighbour sitting in its left side
    cv2.circle(labels, (150, 50), 20, 3, -1)       # a convex rock
    labels[90:95, 10:15] = 4                       # the ball (not a rock): never filled
    rock = np.array([True, True, True, False])
    filled = convex_fill_rocks(labels, rock)
    assert (filled[40:60, 60:81] == 1).sum() > 0.8 * 20 * 21       # the notch is the rock's again
    assert np.array_equal(filled == 2, labels == 2)                 # the neighbour is untouched
    assert np.array_equal(filled == 4, labels == 4)
    # a raster disc is convex but for its staircase: the hull's edges take in the pixels they
    # touch along it (a quarter of a pixel around the outline, 2.5% of this disc)
    assert ((filled == 3) & (labels != 3)).sum() < 0.04 * (labels == 3).sum()
    assert not ((filled != labels) & (labels > 0)).any()            # only background changed


def test_boundary_weight_splits_touching_rocks_along_the_boundary_the_network_sees():
    """Two touching discs whose distance (centre seeds) puts the watershed's split in the
    middle, where the network's boundary lies off it: weighting the boundary moves the split
    onto it, and the rocks come out as the truth."""
    truth = np.zeros((80, 160), np.int32)
    cv2.circle(truth, (55, 40), 30, 1, -1)
    cv2.circle(truth, (105, 40), 20, 2, -1)        # the smaller rock overlaps the larger one's edge
    outputs = _perfect_outputs(truth.astype(np.int64))
    # a distance that has lost the rocks' sizes: two equal cones, so its valley is the middle
    yy, xx = np.mgrid[:80, :160]
    cones = np.maximum(1 - np.hypot(yy - 40, xx - 55) / 40, 1 - np.hypot(yy - 40, xx - 105) / 40)
    outputs[4] = np.log(np.clip(cones, 1e-3, 0.999) / (1 - np.clip(cones, 1e-3, 0.999)))

    def small_rock_iou(config):
        decoded = decode_instances(outputs, config)
        label = decoded.labels[40, 105]
        return ((decoded.labels == label) & (truth == 2)).sum() / ((decoded.labels == label) | (truth == 2)).sum()

    assert small_rock_iou(UNetConfig(seed_h=0.3, boundary_weight=2.0)) > small_rock_iou(UNetConfig(seed_h=0.3)) + 0.05


def test_merge_joins_the_pieces_of_a_rock_the_network_saw_no_edge_between():
    """A rock cut in two by the watershed (a second peak of its distance) comes back whole when
    the network's boundary along the cut is low; two rocks with the boundary seen between them,
    and a rock touching no one, stay as they are; the labels come out numbered 1..m."""
    labels = np.zeros((60, 200), np.int32)
    labels[10:50, 10:40], labels[10:50, 40:70] = 1, 2         # one rock, cut down the middle
    labels[10:50, 100:130], labels[10:50, 130:160] = 3, 4     # two rocks side by side
    labels[10:50, 180:195] = 5                                # a rock on its own
    boundary = np.full(labels.shape, 0.05, np.float32)
    boundary[:, 128:132] = 0.9                                # the edge the network sees
    merged = merge_unseparated(labels, boundary, 0.15)
    assert set(np.unique(merged)) == {0, 1, 2, 3, 4}
    assert len(np.unique(merged[10:50, 10:70])) == 1 and merged[20, 20] > 0    # whole again
    assert merged[20, 110] != merged[20, 150]                 # the seen edge keeps two rocks
    assert np.array_equal(merged > 0, labels > 0)             # no pixel changes side
    assert np.array_equal(merge_unseparated(labels, boundary, 0.0), labels)    # 0: never merged
    # a weak cut only where the threshold is above its mean boundary
    boundary[:, 38:42] = 0.3
    assert merge_unseparated(labels, boundary, 0.15)[20, 20] != merge_unseparated(labels, boundary, 0.15)[20, 60]
    assert merge_unseparated(labels, boundary, 0.4)[20, 20] == merge_unseparated(labels, boundary, 0.4)[20, 60]


def test_smoothing_takes_a_spur_and_a_notch_off_a_rocks_outline():
    """A disc with a one-pixel spur and a one-pixel notch: smoothed by a pixel, the spur and the
    notch go, the disc keeps its area within a few percent, and two touching rocks keep their
    shared edge where it was."""
    labels = np.zeros((80, 160), np.int32)
    cv2.circle(labels, (40, 40), 25, 1, -1)
    labels[40, 65:72] = 1                                     # a pixel-wide spur to the right
    labels[10:40, 40] = 0                                     # a pixel-wide notch from the top
    labels[10:70, 100:130], labels[10:70, 130:150] = 2, 3     # two rocks sharing an edge
    smoothed = smooth_outlines(labels, 1.0)
    assert (smoothed[40, 67:72] == 0).all()                   # the spur is gone
    assert (smoothed[20:36, 40] == 1).all()                   # the notch is filled
    assert (smoothed == 1).sum() == pytest.approx(np.pi * 25 ** 2, rel=0.04)
    assert (smoothed[20:60, 102:128] == 2).all() and (smoothed[20:60, 131:148] == 3).all()
    assert (smoothed[20:60, 129] == 2).all() and (smoothed[20:60, 130] == 3).all()


def test_decoding_merges_and_smooths_only_when_asked():
    """The committed decoding of a network's outputs is unchanged with both settings off
    (their default), and a rock the watershed split in two comes back whole with the merge on."""
    truth = np.zeros((80, 160), np.int32)
    cv2.ellipse(truth, (80, 40), (60, 22), 0, 0, 360, 1, -1)  # one long rock
    outputs = _perfect_outputs(truth.astype(np.int64))
    # a distance with two peaks along the rock (as a network gives a long one), no edge between
    yy, xx = np.mgrid[:80, :160]
    cones = np.maximum(1 - np.hypot(yy - 40, xx - 50) / 30, 1 - np.hypot(yy - 40, xx - 110) / 30)
    outputs[4] = np.log(np.clip(cones, 1e-3, 0.999) / (1 - np.clip(cones, 1e-3, 0.999)))
    config = UNetConfig(seed_h=0.3)
    assert decode_instances(outputs, config).count == 2
    assert decode_instances(outputs, replace(config, merge_below_boundary=0.15)).count == 1
    plain = decode_instances(outputs, config)
    assert np.array_equal(decode_instances(outputs, replace(config, merge_below_boundary=0.0, smooth_px=0.0)).labels,
                          plain.labels)
    # a sliver rock a pixel wide is gone after smoothing, and so is its score: no empty instance
    truth = np.zeros((80, 160), np.int32)
    cv2.circle(truth, (40, 40), 20, 1, -1)
    truth[10:70, 120:122] = 2                                 # two pixels wide, 60 long
    outputs = _perfect_outputs(truth.astype(np.int64))
    outputs[3][truth == 2] = -4.0                             # a network that sees no edge in it ...
    outputs[4][truth == 2] = np.where(np.arange(10, 70) == 40, 2.0, 1.0).repeat(2).reshape(60, 2).ravel()  # ... a peak
    sliver = decode_instances(outputs, UNetConfig(seed_h=0.05, min_area_px=12))
    smoothed = decode_instances(outputs, UNetConfig(seed_h=0.05, min_area_px=12, smooth_px=1.5))
    assert sliver.count == 2 and smoothed.count == 1 and len(smoothed.scores) == 1
    assert all(mask.any() for mask in smoothed.masks())


def _oracle_segmenter(truth: np.ndarray, config: UNetConfig):
    """A U-Net segmenter whose network is an oracle: it answers the truth resized to whatever
    working size the photo is shown at; also the list of the (padded) sizes it was shown."""
    import torch

    shown = []

    def oracle(tensor):
        height, width = tensor.shape[2:]
        shown.append((height, width))
        work_height, work_width = segmenter.working_size(*truth.shape)     # the photo inside the padding
        resized = cv2.resize(truth, (work_width, work_height), interpolation=cv2.INTER_NEAREST)
        padded = np.pad(resized, ((0, height - work_height), (0, width - work_width)))
        return torch.from_numpy(_perfect_outputs(padded.astype(np.int64))[None])

    segmenter = object.__new__(UNetSegmenter)
    segmenter.device, segmenter.model, segmenter.flip_average = "cpu", oracle, False
    segmenter.config = config
    return segmenter, shown


def _assert_labelled_at_photo_size(found, truth: np.ndarray) -> None:
    """Instances at the photo's size, numbered 1..n with their scores, close to the truth."""
    from agg_core.instance_metrics import label_iou_matrix, score_instances

    assert found.labels.shape == truth.shape and found.labels.max() == found.count == len(found.scores)
    scores = score_instances(label_iou_matrix(found.labels, truth)[0])
    assert scores.ground_truth > 90 and scores.completeness > 0.9 and scores.precision > 0.8


def test_small_photos_are_enlarged_to_min_side_and_labelled_at_their_own_size():
    """`min_side_px`: the network sees the photo enlarged (here an oracle network that answers
    the truth at whatever size it is shown), and the instances come back at the photo's size,
    numbered 1..n with their scores, close to the truth; a photo already large enough is left
    as it is."""
    truth = _touching_rocks((150, 210), 16, seed=3)
    segmenter, shown = _oracle_segmenter(truth, UNetConfig(min_side_px=300))
    assert segmenter.working_size(150, 210) == (300, 420) and segmenter.working_size(400, 300) == (400, 300)
    found = segmenter.segment(np.zeros((150, 210, 3), np.uint8))
    assert shown == [(304, 432)]                         # enlarged, then padded to a multiple of 16
    _assert_labelled_at_photo_size(found, truth)
    segmenter.config = UNetConfig(min_side_px=100)
    segmenter.segment(np.zeros((150, 210, 3), np.uint8))
    assert shown[-1] == (160, 224)                       # large enough: only padded


def test_large_photos_are_shrunk_to_shrink_side_and_labelled_at_their_own_size():
    """`shrink_side_px`: a photo with a longer short side is shown to the network shrunk, and
    its instances come back at the photo's own size, close to the truth."""
    truth = _touching_rocks((300, 420), 32, seed=5)
    segmenter, shown = _oracle_segmenter(truth, UNetConfig(min_side_px=100, shrink_side_px=150))
    assert segmenter.working_size(300, 420) == (150, 210) and segmenter.working_size(120, 200) == (120, 200)
    found = segmenter.segment(np.zeros((300, 420, 3), np.uint8))
    assert shown == [(160, 224)]                         # shrunk, then padded to a multiple of 16
    _assert_labelled_at_photo_size(found, truth)


def test_flip_average_mirrors_the_second_pass_back_before_averaging():
    """`flip_average`: the second pass sees the photo mirrored left to right, and its outputs
    must be mirrored back: an oracle network that reads the (lopsided) truth from the photo's
    pixels gives the truth again; averaged unmirrored, the rocks would blur into their mirror
    images and fail to match."""
    import torch
    from agg_core.instance_metrics import label_iou_matrix, score_instances

    truth = _touching_rocks((150, 210), 16, seed=4)
    truth[:, :40] = 0                                      # lopsided: no rocks on the left
    photo = np.stack([truth % 256, truth // 256, np.zeros_like(truth)], axis=2).astype(np.uint8)
    shown = []

    def oracle(tensor):                                    # the labels the photo's pixels spell
        shown.append(tensor.shape[2:])
        pixels = (tensor[0, :2].numpy() * 255).round().astype(np.int64)
        return torch.from_numpy(_perfect_outputs(pixels[0] + 256 * pixels[1])[None])

    segmenter = object.__new__(UNetSegmenter)
    segmenter.device, segmenter.model, segmenter.flip_average = "cpu", oracle, True
    segmenter.config = UNetConfig(min_side_px=0)
    found = segmenter.segment(photo)
    assert len(shown) == 2                                 # the plain and the mirrored pass
    scores = score_instances(label_iou_matrix(found.labels, truth)[0])
    assert scores.ground_truth > 60 and scores.completeness > 0.9 and scores.precision > 0.9   # unmirrored: 0.79
    assert not found.labels[:, :30].any()
    segmenter.flip_average = False                         # a mirror-true network: the same as one pass
    np.testing.assert_array_equal(segmenter.segment(photo).labels, found.labels)


def test_a_thin_strip_is_not_enlarged_beyond_the_working_pixel_cap():
    from agg_segment2d.models.unet import MAX_WORKING_PIXELS

    segmenter = object.__new__(UNetSegmenter)
    segmenter.config = UNetConfig(min_side_px=720, shrink_side_px=0)   # enlargement alone
    height, width = segmenter.working_size(4, 20000)           # 180 times would be 720 x 3.6 M px
    assert height * width <= MAX_WORKING_PIXELS * 1.01 and height > 4
    assert segmenter.working_size(2000, 2000) == (2000, 2000)   # already larger: as it is


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    from test_seg2d_baseline import write_disc_dataset

    return write_disc_dataset(tmp_path_factory.mktemp("images"), ball=True)


def test_h_maxima_by_component_equals_skimage_on_the_whole_image():
    """Bumps of every height (some below h, some touching only diagonally) on a zero
    background, noise on top: the per-component seeds are skimage's, pixel for pixel."""
    import scipy.ndimage
    import skimage.morphology
    from agg_segment2d.models.unet import h_maxima_by_component

    rng = np.random.default_rng(7)
    image = np.zeros((160, 200), np.float32)
    for _ in range(60):
        y, x, r = rng.integers(5, 155), rng.integers(5, 195), rng.integers(3, 12)
        yy, xx = np.ogrid[:160, :200]
        bump = np.clip(1 - np.hypot(yy - y, xx - x) / r, 0, None) * rng.uniform(0.03, 1.0)
        image = np.maximum(image, bump.astype(np.float32))
    image[image > 0] += rng.normal(0, 0.01, int((image > 0).sum())).astype(np.float32)
    image = np.clip(image, 0, None)
    image[40, 40], image[41, 41] = 0.9, 0.8          # two pixels joined only through a corner
    for h in (0.05, 0.1, 0.3):
        expected = skimage.morphology.h_maxima(image, h).astype(bool)
        assert np.array_equal(h_maxima_by_component(image, h), expected), h
    assert scipy.ndimage.label(image > 0)[1] > 5      # many components, or the test proves little


def test_unet_training_is_seeded_resumes_and_segments(tiny_dataset, tmp_path):
    from agg_segment2d.models.training import TrainConfig, train

    config = TrainConfig(architecture="unet", epochs=1, batch_size=2, learning_rate=2e-3, crop_px=128,
                         crops_per_image=2, warmup_steps=2)
    first = train(tiny_dataset, tmp_path / "a.pt", config, progress=False, log=lambda _: None)
    again = train(tiny_dataset, tmp_path / "b.pt", config, progress=False, log=lambda _: None)
    assert again["history"][0]["loss"] == pytest.approx(first["history"][0]["loss"], rel=1e-5)
    lines = []
    resumed = train(tiny_dataset, tmp_path / "a.pt", TrainConfig(**{**config.__dict__, "epochs": 2}), progress=False,
                    log=lines.append)
    assert any("after epoch 1" in line for line in lines) and [h["epoch"] for h in resumed["history"]] == [1, 2]
    assert (tmp_path / "a.pt").stat().st_size < 50e6
    segmenter = UNetSegmenter(tmp_path / "a.pt")
    image = np.full((237, 301, 3), 90, np.uint8)                     # not a multiple of 16: padded inside
    instances = segmenter.segment(image)
    assert instances.labels.shape == (237, 301) and instances.labels.max() == instances.count


def test_the_dice_weight_adds_the_masks_soft_dice_loss_to_the_training_loss():
    """`--dice-weight W`: the same network on the same batch costs W x (1 - soft Dice of its
    rock-or-ball probability against the truth) more; the Dice term lies in (0, 1)."""
    import torch
    from agg_segment2d.models.training import TrainConfig, _UNetTask

    labels = np.zeros((2, 64, 64), np.int64)
    labels[0, 10:30, 10:30], labels[1, 30:60, 5:40] = 1, 2
    images = torch.from_numpy(np.random.default_rng(0).random((2, 3, 64, 64), np.float32))
    losses = []
    for weight in (0.0, 1.0, 2.0):
        task = _UNetTask(TrainConfig(dice_weight=weight, seed=3), UNetConfig(widths=(8, 16, 24)))
        batch = task.collate([(image, label) for image, label in zip(images, labels)])
        with torch.no_grad():
            losses.append(float(task.loss(*batch, "cpu")))
    dice_term = losses[1] - losses[0]
    assert 0 < dice_term < 1
    assert losses[2] - losses[0] == pytest.approx(2 * dice_term, rel=1e-4)


def test_onnxruntime_runs_the_same_network_as_torch(tmp_path):
    """The default runtime on a CPU is ONNX Runtime (faster); it must give torch's outputs, at
    any photo size (the export's height and width are dynamic), and the same instances; a
    runtime that cannot be had is refused, not silently replaced."""
    import torch
    from agg_core.errors import UsageError
    from agg_segment2d.models.registry import make_segmenter
    from agg_segment2d.models.unet import build_unet, save_unet

    config = UNetConfig(widths=(8, 16, 32), min_side_px=0)
    model = build_unet(config, seed=3)
    with torch.no_grad():                     # batch statistics that are not the identity
        for module in model.modules():
            if isinstance(module, torch.nn.BatchNorm2d):
                module.running_mean.uniform_(-0.2, 0.2)
                module.running_var.uniform_(0.5, 1.5)
    save_unet(tmp_path / "w.pt", model, config)
    fast = UNetSegmenter(tmp_path / "w.pt", device="cpu")
    plain = UNetSegmenter(tmp_path / "w.pt", device="cpu", runtime="torch")
    assert (fast.runtime, plain.runtime) == ("onnxruntime", "torch")
    rng = np.random.default_rng(0)
    for height, width in [(64, 96), (237, 301)]:
        photo = rng.integers(0, 256, (height, width, 3), np.uint8)
        np.testing.assert_allclose(fast._network_outputs(photo), plain._network_outputs(photo), atol=1e-4)
        np.testing.assert_array_equal(fast.segment(photo).labels, plain.segment(photo).labels)
    with pytest.raises(UsageError, match="runtime"):
        make_segmenter("unet", tmp_path / "w.pt", runtime="tensorrt")
    for model in ("maskrcnn", "watershed"):       # a runtime they would ignore is refused, not dropped
        with pytest.raises(UsageError, match="unet model only"):
            make_segmenter(model, runtime="onnxruntime")
        with pytest.raises(UsageError, match="min_score applies to the unet model only"):
            make_segmenter(model, min_score=0.5)
        with pytest.raises(UsageError, match="shrink_side_px applies to the unet model only"):
            make_segmenter(model, shrink_side_px=1024)
    assert make_segmenter("unet", tmp_path / "w.pt", min_score=0.3).config.min_score == 0.3
    assert make_segmenter("unet", tmp_path / "w.pt", shrink_side_px=1024).config.shrink_side_px == 1024
    with pytest.raises(UsageError, match="shrink_side_px -5"):
        make_segmenter("unet", tmp_path / "w.pt", shrink_side_px=-5)
    assert make_segmenter("unet", tmp_path / "w.pt").config.min_score == UNetConfig().min_score
    # the committed weights' sizes: a 12 MP phone photo and a 2048 x 1536 one shrunk to a 1024 px
    # short side, a 1024 x 768 and a 640 x 480 one as they are, a 250 px belt photo enlarged to
    # 450 px (the real-photo default); the synthetic-only weights enlarge 640 x 480 to 720 px
    committed = make_segmenter("unet")
    assert committed.working_size(3024, 4032) == (1024, 1365) and committed.working_size(1536, 2048) == (1024, 1365)
    assert committed.working_size(768, 1024) == (768, 1024) and committed.working_size(480, 640) == (480, 640)
    assert committed.working_size(250, 250) == (450, 450)
    assert make_segmenter("unet", "unet_synthetic").working_size(480, 640) == (720, 960)
    with pytest.raises(UsageError, match="min_score 1.5"):
        make_segmenter("unet", tmp_path / "w.pt", min_score=1.5)
    # the merge and smoothing: set, refused out of range, the committed default's own
    tuned = make_segmenter("unet", tmp_path / "w.pt", merge_below_boundary=0.2, smooth_px=1.5).config
    assert (tuned.merge_below_boundary, tuned.smooth_px) == (0.2, 1.5)
    with pytest.raises(UsageError, match="merge_below_boundary 1.0"):
        make_segmenter("unet", tmp_path / "w.pt", merge_below_boundary=1.0)
    with pytest.raises(UsageError, match="smooth_px -1"):
        make_segmenter("unet", tmp_path / "w.pt", smooth_px=-1)
    with pytest.raises(UsageError, match="smooth_px applies to the unet model only"):
        make_segmenter("watershed", smooth_px=1.0)
    assert (committed.config.merge_below_boundary, committed.config.smooth_px) == (0.15, 1.0)
    with pytest.raises(ValueError, match="onnxruntime: needs"):
        UNetSegmenter(tmp_path / "w.pt", device="cuda", runtime="onnxruntime")


def test_report_writes_pngs_and_a_page(tmp_path):
    from agg_core.gradation import gradation, log_bin_edges
    from agg_core.report import Curve, write_report

    sizes = np.random.default_rng(0).lognormal(np.log(0.15), 0.3, 200)
    g = gradation(sizes, log_bin_edges(0.01, 1.0), size_metric="equivalent_diameter_m", size_unit="m")
    curve = Curve(g.size_metric, g.size_unit, g.weighting, g.bin_edges, g.counts, g.percent_passing, g.sample_size,
                  sample_id="run", truth=sizes * 1.02)
    page = write_report(tmp_path, "test", [curve], inches=True, pictures={"overlay.png": cv2.imencode(
        ".png", np.zeros((8, 8, 3), np.uint8))[1].tobytes()})
    text = page.read_text()
    assert "ESD (in.)" in text and "data:image/png;base64," in text and (tmp_path / "overlay.png").is_file()
    assert (tmp_path / "run_equivalent_diameter_m.png").read_bytes()[:4] == b"\x89PNG"


def test_unet_second_stage_goes_on_from_saved_weights_over_several_datasets(tiny_dataset, tmp_path):
    """--init: the saved U-Net goes on (its own settings, a fresh schedule) and starts below a
    run from scratch; several datasets train as one (their photos together, in order)."""
    from agg_segment2d.models.training import StockpileCrops, TrainConfig, train
    from agg_segment2d.models.unet import UNetConfig, load_unet

    config = TrainConfig(architecture="unet", epochs=3, batch_size=2, learning_rate=3e-3, crop_px=128,
                         crops_per_image=2, warmup_steps=2)
    first = train(tiny_dataset, tmp_path / "first.pt", config, UNetConfig(widths=(8, 16, 24)), progress=False,
                  log=lambda _: None)
    stage = TrainConfig(**{**config.__dict__, "epochs": 1, "learning_rate": 1e-3})
    second = train([tiny_dataset, tiny_dataset], tmp_path / "second.pt", stage, UNetConfig(),
                   init=tmp_path / "first.pt", progress=False, log=lambda _: None)
    scratch = train(tiny_dataset, tmp_path / "scratch.pt", stage, UNetConfig(widths=(8, 16, 24)), progress=False,
                    log=lambda _: None)
    assert second["history"][0]["loss"] < scratch["history"][0]["loss"]
    assert second["init"]["metadata"]["history"] == first["history"]
    assert load_unet(tmp_path / "second.pt")[1].widths == (8, 16, 24)       # the saved architecture, not the passed one
    assert second["dataset"] == [str(tiny_dataset)] * 2
    one, two = StockpileCrops(tiny_dataset, config), StockpileCrops([tiny_dataset, tiny_dataset], config)
    assert len(two) == 2 * len(one) and two.images[len(one.images)][1] == one.images[0][1]


def test_a_widened_unet_computes_what_the_narrow_one_did_and_trains_on(tiny_dataset, tmp_path):
    """--widen (Net2Net): every level wider, the same outputs as the trained narrow network
    (its batch norms with statistics that are not the identity), the copies split unevenly
    so they can grow apart; a stage goes on from it and saves the wider architecture; a
    narrower width or a missing --init is refused."""
    import torch
    from agg_segment2d.models.training import TrainConfig, train
    from agg_segment2d.models.unet import build_unet, load_unet, widen_unet

    narrow_config = UNetConfig(widths=(8, 16, 24))
    narrow = build_unet(narrow_config, seed=2)
    with torch.no_grad():
        for module in narrow.modules():
            if isinstance(module, torch.nn.BatchNorm2d):
                module.running_mean.uniform_(-0.3, 0.3)
                module.running_var.uniform_(0.5, 2.0)
                module.weight.uniform_(0.5, 1.5)
    wide, wide_config = widen_unet(narrow, narrow_config, (12, 20, 24), seed=5)
    assert wide_config.widths == (12, 20, 24) and wide_config.seed_h == narrow_config.seed_h
    assert wide.down[0][0].weight.shape == (12, 3, 3, 3) and wide.merge[-1][0].weight.shape == (12, 24, 3, 3)
    image = torch.rand(2, 3, 32, 48)
    with torch.no_grad():
        np.testing.assert_allclose(wide.eval()(image).numpy(), narrow.eval()(image).numpy(), atol=1e-4)
    head = wide.head.weight.detach()[0, :, 0, 0]            # the copies' shares differ
    assert len(np.unique(np.round(head.numpy(), 6))) > 8
    with pytest.raises(ValueError, match="none narrower"):
        widen_unet(narrow, narrow_config, (8, 12, 24))

    config = TrainConfig(architecture="unet", epochs=1, batch_size=2, learning_rate=1e-3, crop_px=128,
                         crops_per_image=1, warmup_steps=1)
    train(tiny_dataset, tmp_path / "narrow.pt", config, narrow_config, progress=False, log=lambda _: None)
    metadata = train(tiny_dataset, tmp_path / "wide.pt", config, init=tmp_path / "narrow.pt", widen_to=(12, 20, 24),
                     progress=False, log=lambda _: None)
    assert load_unet(tmp_path / "wide.pt")[1].widths == (12, 20, 24) and metadata["widened_to"] == [12, 20, 24]
    with pytest.raises(ValueError, match="widen_to"):
        train(tiny_dataset, tmp_path / "x.pt", config, narrow_config, widen_to=(12, 20, 24), progress=False,
              log=lambda _: None)


def test_unet_decoding_setting_is_saved_and_a_finished_run_resaves_with_it(tiny_dataset, tmp_path):
    """`--seed-h` and `--min-side-px`: stored with the weights; the same finished command with
    them re-saves the same network at once (the checkpoint is complete), and a later stage
    inherits them."""
    import torch
    from agg_segment2d.models.training import TrainConfig, train
    from agg_segment2d.models.unet import UNetConfig, load_unet

    config = TrainConfig(architecture="unet", epochs=1, batch_size=2, learning_rate=3e-3, crop_px=128,
                         crops_per_image=1, warmup_steps=1)
    out = tmp_path / "unet.pt"
    train(tiny_dataset, out, config, UNetConfig(widths=(8, 16, 24)), progress=False, log=lambda _: None)
    before, before_config, _ = load_unet(out)
    assert before_config.seed_h == UNetConfig().seed_h and before_config.min_side_px == 720
    logged = []
    train(tiny_dataset, out, config, UNetConfig(widths=(8, 16, 24)), decoding={"seed_h": 0.1, "min_side_px": 0},
          progress=False, log=logged.append)
    after, after_config, _ = load_unet(out)
    assert after_config.seed_h == 0.1 and after_config.min_side_px == 0 and after_config.widths == (8, 16, 24)
    assert any("resuming" in line for line in logged) and not any(line.startswith("epoch") for line in logged)
    for name, tensor in before.state_dict().items():
        assert torch.equal(tensor, after.state_dict()[name]), name
    train(tiny_dataset, tmp_path / "stage2.pt", config, init=out, progress=False, log=lambda _: None)
    inherited = load_unet(tmp_path / "stage2.pt")[1]
    assert inherited.seed_h == 0.1 and inherited.min_side_px == 0
    # zero epochs from saved weights: the network as it is, re-saved with the decoding given
    resaved = tmp_path / "resaved.pt"
    history = train(tiny_dataset, resaved, replace(config, epochs=0), init=out, decoding={"grow_px": 2},
                    progress=False, log=lambda _: None)["history"]
    network, resaved_config, _ = load_unet(resaved)
    assert history == [] and resaved_config.grow_px == 2 and resaved_config.seed_h == 0.1
    for name, tensor in after.state_dict().items():
        assert torch.equal(tensor, network.state_dict()[name]), name


def test_weights_of_another_model_or_junk_are_refused_with_the_file_named(tmp_path):
    from agg_core.errors import AggError
    from agg_segment2d.models.maskrcnn import load_model
    from agg_segment2d.models.registry import default_weights
    from agg_segment2d.models.unet import load_unet

    with pytest.raises(AggError, match="seg2d_maskrcnn.pt: not unet weights"):
        load_unet(default_weights("maskrcnn"))
    with pytest.raises(AggError, match="seg2d_unet.pt: not maskrcnn weights .architecture 'unet'"):
        load_model(default_weights("unet"))
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(AggError, match="junk.pt: cannot read unet weights"):
        load_unet(tmp_path / "junk.pt")
    assert load_unet(default_weights("unet"))[1].widths == (16, 32, 64, 96, 128)
