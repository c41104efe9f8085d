"""Shape percentage (seed ch. 10) on shapes whose visible share is known."""

from __future__ import annotations

import numpy as np
import pytest
from agg_complete.core.shape_percentage import passes_sp, shape_percentage, surface_spacing
from agg_core.directions import fibonacci_directions


def _sphere(count=6000, radius=0.05, seed=0):
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(count, 3))
    return radius * directions / np.linalg.norm(directions, axis=1, keepdims=True)


def test_complete_and_half_shapes():
    sphere = _sphere()
    assert shape_percentage(sphere) > 0.99
    # the visible half of a sphere seen from +z, SP about its centroid: the centroid moves
    # towards the cap, so the cap covers more than half of the directions from it
    half = sphere[sphere[:, 2] > 0]
    assert 0.5 < shape_percentage(half) < 0.9
    # about the true centre, half the directions meet the half sphere
    assert shape_percentage(half, centroid=np.zeros(3)) == pytest.approx(0.5, abs=0.03)


def test_caps_cover_their_solid_angle_and_the_threshold():
    sphere = _sphere(12000)
    for height in (-0.5, 0.0, 0.5):                       # cap z > height * r: share (1 - height) / 2
        cap = sphere[sphere[:, 2] > height * 0.05]
        assert shape_percentage(cap, centroid=np.zeros(3)) == pytest.approx((1 - height) / 2, abs=0.03)
    assert passes_sp(0.8) and not passes_sp(0.7) and not passes_sp(float("nan"))
    assert np.isnan(shape_percentage(np.zeros((2, 3))))


def test_directions_are_unit_and_even():
    rays = fibonacci_directions(1000)
    assert np.allclose(np.linalg.norm(rays, axis=1), 1) and np.abs(rays.mean(axis=0)).max() < 0.01
    assert surface_spacing(_sphere()) > 0
