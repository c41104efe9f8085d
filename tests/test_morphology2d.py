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
