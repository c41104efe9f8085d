"""2D morphology of silhouettes (agg_core.morphology2d)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from agg_core.morphology2d import MorphologyError2D, feret_diameters, morphology_of_mask


def _disc(radius: int, size: int = 400) -> np.ndarray:
    mask = np.zeros((size, size), np.uint8)
    cv2.circle(mask, (size // 2, size // 2), radius, 1, -1)
    return mask


def test_disc_is_round_and_its_esd_is_its_diameter():
    morphology = morphology_of_mask(_disc(100), scale_m_per_px=0.001)
    assert morphology.equivalent_diameter_m == pytest.approx(0.2, rel=0.01)
    assert morphology.feret_max_m == pytest.approx(0.201, rel=0.01)
    assert morphology.flat_elongated_ratio == pytest.approx(1.0, abs=0.02)
    assert morphology.circularity == pytest.approx(1.0, abs=0.03)
    assert morphology.perimeter_m == pytest.approx(np.pi * 0.201, rel=0.02)


def test_rectangle_feret_follows_the_seed_definition():
    mask = np.zeros((200, 200), np.uint8)
    mask[50:70, 30:110] = 1                              # 80 x 20 px
    morphology = morphology_of_mask(mask)
    # L_max is the longest caliper (the diagonal), L_min the width perpendicular to it
    diagonal = np.hypot(80, 20)
    assert morphology.feret_max_m == pytest.approx(diagonal, rel=1e-6)
    assert morphology.feret_min_m == pytest.approx(2 * 80 * 20 / diagonal, rel=1e-6)
    assert morphology.area_m2 == 1600
    assert morphology.perimeter_m == pytest.approx(200, rel=0.01)
    assert morphology.circularity == pytest.approx(4 * np.pi * 1600 / 200**2, rel=0.02)


def test_rotation_does_not_change_the_indices():
    base = np.zeros((400, 400), np.uint8)
    box = cv2.boxPoints(((200, 200), (180, 60), 0.0)).astype(np.int32)
    cv2.fillPoly(base, [box], 1)
    rotated = np.zeros_like(base)
    cv2.fillPoly(rotated, [cv2.boxPoints(((200, 200), (180, 60), 37.0)).round().astype(np.int32)], 1)
    a, b = morphology_of_mask(base), morphology_of_mask(rotated)
    assert b.feret_max_m == pytest.approx(a.feret_max_m, rel=0.02)
    assert b.flat_elongated_ratio == pytest.approx(a.flat_elongated_ratio, rel=0.03)
    assert b.equivalent_diameter_m == pytest.approx(a.equivalent_diameter_m, rel=0.01)


def test_degenerate_inputs():
    assert feret_diameters(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]))[:2] == (2.0, 0.0)
    single = np.zeros((5, 5), bool)
    single[2, 2] = True
    assert morphology_of_mask(single).feret_max_m == pytest.approx(np.sqrt(2))   # one pixel's square
    with pytest.raises(MorphologyError2D, match="empty"):
        morphology_of_mask(np.zeros((4, 4), bool))


def test_ellipsoid_follows_the_seeds_four_steps():
    from agg_core.morphology2d import ellipsoid_from_silhouette

    # 2D FER 1.5 below the assumed 3D FER 2.5: L_min is the intermediate axis, a = c / 2.5
    e = ellipsoid_from_silhouette(0.30, 0.20, 2.5)
    assert (e.c, e.b, e.a) == pytest.approx((0.15, 0.10, 0.06)) and not e.fer_rejected
    assert e.volume_m3 == pytest.approx(4 / 3 * np.pi * 0.06 * 0.10 * 0.15)
    assert e.mass_kg(2.65) == pytest.approx(e.volume_m3 * 2650)
    # 2D FER 3 above it: the shortest axis is in view, the 3D FER is rejected, a = b = L_min / 2
    e = ellipsoid_from_silhouette(0.30, 0.10, 2.5)
    assert (e.c, e.b, e.a) == pytest.approx((0.15, 0.05, 0.05)) and e.fer_rejected
    with pytest.raises(MorphologyError2D):
        ellipsoid_from_silhouette(0.1, 0.2, 2.0)


def test_gradation_curves_by_count_and_by_mass_and_accumulation():
    from agg_core.gradation import gradation, log_bin_edges, summarise_metric

    edges = np.array([0.1, 0.2, 0.3, 0.4])
    sizes = np.array([0.05, 0.15, 0.15, 0.25, 0.35, 0.5, np.nan])
    by_count = gradation(sizes, edges, size_metric="equivalent_diameter_m", size_unit="m")
    assert by_count.counts.tolist() == [2, 1, 1] and by_count.rejected == 1
    # one of six finer than 0.1, three finer than 0.2, ...
    np.testing.assert_allclose(by_count.percent_passing, [50.0, 66.666667, 83.333333])
    masses = np.array([1, 1, 1, 2, 3, 4, 1.0])
    by_mass = gradation(sizes, edges, size_metric="equivalent_diameter_m", size_unit="m", masses=masses)
    np.testing.assert_allclose(by_mass.percent_passing, 100 * np.array([3, 5, 8]) / 12)
    both = by_count + by_count
    assert both.counts.tolist() == [4, 2, 2] and both.percent_passing == pytest.approx(by_count.percent_passing)
    with pytest.raises(ValueError):
        by_count + by_mass
    summary = summarise_metric("equivalent_diameter_m", "m", sizes)
    assert summary.count == 6 and summary.percentiles[2] == 50.0
    assert log_bin_edges(0.02, 0.9, per_decade=5)[0] <= 0.02 and log_bin_edges(0.02, 0.9, per_decade=5)[-1] >= 0.9


def test_gradation_report_message():
    from agg_core.gradation import gradation, summarise_metric
    from agg_ros.agg_convert import gradation_to_msg

    sizes = np.array([0.12, 0.18, 0.25])
    report = gradation_to_msg(gradation(sizes, [0.1, 0.2, 0.3], size_metric="equivalent_diameter_m", size_unit="m"),
                              [summarise_metric("equivalent_diameter_m", "m", sizes)], sample_id="pile 1")
    assert list(report.counts) == [2, 1] and list(report.percent_passing) == pytest.approx([66.666667, 100.0])
    assert report.sample_size == 3 and report.weighting == "count" and report.summaries[0].count == 3
