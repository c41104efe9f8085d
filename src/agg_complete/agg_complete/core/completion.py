"""Completing partial rock clouds with the trained SnowflakeNet, in metres: each partial is
resampled to the network's input size, normalised (centroid, largest radius), completed in
batches and put back in its own frame. The committed weights are the default."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from agg_core.errors import UsageError
from agg_core.morphology3d import Morphology3D, morphology_of_points
from agg_core.pointsampling import resample_points

__all__ = ["WEIGHTS_DIR", "ShapeCompleter", "default_completion_weights", "measure_completed", "without_stray_points"]

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"
_DEFAULT_WEIGHTS = "completion_snowflake.pt"


def default_completion_weights() -> Path:
    return WEIGHTS_DIR / _DEFAULT_WEIGHTS


class ShapeCompleter:
    """`complete(partials)`: a list of (N_i, 3) clouds in m -> the completed (M, 3) clouds."""

    def __init__(self, weights: str | Path | None = None, *, device: str | None = None, batch_size: int = 16,
                 seed: int = 0):
        import torch

        from agg_complete.models.snowflake import load_snowflake

        path = Path(weights) if weights else default_completion_weights()
        if not path.is_file():
            raise UsageError(f"completion weights {path} not found (train them with `agg train completion`)")
        self.device = device or ("cuda" if torch.cuda.is_available() else "cpu")
        self.model, self.metadata = load_snowflake(path, device=self.device)
        self.config = self.model.config
        self.batch_size, self.seed = batch_size, seed
        self.weights = path

    @property
    def output_points(self) -> int:
        return self.config.output_points

    def complete(self, partials: list[np.ndarray]) -> list[np.ndarray]:
        import torch

        from agg_complete.models.snowflake import denormalise, normalise_partial

        results: list[np.ndarray] = []
        # the repeats that pad a sparse partial are drawn from a fixed seed: same input, same shape
        rng = np.random.default_rng(self.seed)
        for start in range(0, len(partials), self.batch_size):
            frames, inputs = [], []
            for partial in partials[start:start + self.batch_size]:
                normalised, centre, scale = normalise_partial(partial)
                frames.append((centre, scale))
                inputs.append(resample_points(normalised, self.config.input_points, rng))
            with torch.no_grad():
                completed = self.model(torch.as_tensor(np.stack(inputs), device=self.device))[-1].cpu().numpy()
            results.extend(denormalise(points, centre, scale) for points, (centre, scale) in zip(completed, frames))
        return results


def without_stray_points(points: np.ndarray, *, neighbours: int = 20, std_ratio: float = 2.0) -> np.ndarray:
    """The completed cloud less the stray points the point deconvolution scatters (Open3D's
    statistical outlier removal: mean distance to 20 neighbours beyond 2 sigma). A convex
    hull grows to every stray point and over every concavity of the rock. Chosen on the
    validation pairs against the library meshes: it also trims true tips, which about cancels
    the hull's overestimate of concave rocks (`agg eval completion` prints both comparisons)."""
    import open3d as o3d

    points = np.asarray(points, np.float64)
    if len(points) <= neighbours:
        return points
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    _, kept = cloud.remove_statistical_outlier(nb_neighbors=neighbours, std_ratio=std_ratio)
    return points[np.asarray(kept, np.int64)]


def measure_completed(points: np.ndarray) -> Morphology3D:
    """3D morphology (agg_core, convex hull surface) of a completed rock cloud."""
    return morphology_of_points(without_stray_points(points))
