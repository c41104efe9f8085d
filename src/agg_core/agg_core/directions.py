"""Evenly spread unit directions (a Fibonacci lattice on the sphere), for the simulated
sensors, the particle generator's tangent planes and the shape percentage's directional
sphere: one implementation."""

from __future__ import annotations

import numpy as np

__all__ = ["fibonacci_directions"]


def fibonacci_directions(count: int) -> np.ndarray:
    """(count, 3) unit vectors, each covering about the same solid angle."""
    index = np.arange(count) + 0.5
    polar = np.arccos(1 - 2 * index / count)
    azimuth = np.pi * (1 + 5**0.5) * index
    return np.stack([np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)], axis=1)
