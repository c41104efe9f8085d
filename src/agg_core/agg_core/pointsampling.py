"""Fixed-size point sets for the networks: farthest point sampling (fpsample's bucket
KD-line variant, QuickFPS: fast on the CPU, deterministic, and every prefix of its order is
itself a well-spread sample) down to a count, random repetition up
to it. One implementation for the shape-pair generator, training and inference."""

from __future__ import annotations

import fpsample
import numpy as np

__all__ = ["farthest_point_indices", "resample_points"]


def farthest_point_indices(points: np.ndarray, count: int, *, start: int = 0) -> np.ndarray:
    """Indices of `count` farthest-point samples of (N, 3) points (count <= N)."""
    points = np.ascontiguousarray(points, dtype=np.float32)
    if count >= len(points):
        return np.arange(len(points))
    if count <= 0:
        return np.zeros(0, np.int64)
    # KD-tree height 7 suits thousands of points; fpsample needs 2**h <= N
    height = int(max(1, min(7, np.floor(np.log2(len(points))))))
    return np.asarray(fpsample.bucket_fps_kdline_sampling(points, count, h=height, start_idx=start), np.int64)


def resample_points(points: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Exactly `count` points (float32): FPS when there are more, random repeats when fewer;
    zeros for an empty input."""
    points = np.asarray(points, np.float32).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros((count, 3), np.float32)
    if len(points) >= count:
        return points[farthest_point_indices(points, count)]
    extra = rng.integers(len(points), size=count - len(points))
    return np.concatenate([points, points[extra]]).astype(np.float32)
