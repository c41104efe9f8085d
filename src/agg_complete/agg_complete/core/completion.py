"""Completing partial rock clouds with the trained SnowflakeNet, in metres: each partial is
resampled to the network's input size, normalised (centroid, largest radius), completed in
batches and put back in its own frame. The committed weights are the default."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from agg_core.errors import UsageError
from agg_core.morphology3d import Morphology3D, morphology_of_points
from agg_core.pointsampling import resample_points

__all__ = ["STRAY_STD_RATIO", "WEIGHTS_DIR", "ShapeCompleter", "default_completion_weights", "measure_completed",
           "measured_points", "without_stray_points"]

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

    def complete(self, partials: list[np.ndarray], views: int | list[int] = 1) -> list[np.ndarray]:
        """views: per partial (or one for all) how many turns about the vertical it is completed
        from; the turned completions are turned back and united, (views * M, 3). The network
        saw every turn in training, and its errors differ from turn to turn: the union of 4
        halves the ESD, surface and volume MAPE on the validation pairs (`agg eval completion
        --views`)."""
        import torch

        from agg_complete.models.snowflake import denormalise, normalise_partial

        counts = [int(views)] * len(partials) if np.isscalar(views) else [int(v) for v in views]
        if len(counts) != len(partials) or min(counts, default=1) < 1:
            raise ValueError(f"views: one count >= 1 per partial ({len(partials)}), got {views!r}")
        # every (partial, turn) is one network input
        jobs = [(index, turn) for index, count in enumerate(counts) for turn in range(count)]
        outputs: list[list[np.ndarray]] = [[] for _ in partials]
        # the repeats that pad a sparse partial are drawn from a fixed seed: same input, same shape
        rng = np.random.default_rng(self.seed)
        for start in range(0, len(jobs), self.batch_size):
            frames, inputs = [], []
            for index, turn in jobs[start:start + self.batch_size]:
                rotation = _turn_about_vertical(turn, counts[index])
                normalised, centre, scale = normalise_partial(np.asarray(partials[index], np.float64) @ rotation.T)
                frames.append((index, rotation, centre, scale))
                inputs.append(resample_points(normalised, self.config.input_points, rng))
            with torch.no_grad():
                completed = self.model(torch.as_tensor(np.stack(inputs), device=self.device))[-1].cpu().numpy()
            for points, (index, rotation, centre, scale) in zip(completed, frames):
                outputs[index].append(denormalise(points, centre, scale) @ rotation)
        return [np.concatenate(parts) for parts in outputs]


def _turn_about_vertical(turn: int, turns: int) -> np.ndarray:
    angle = 2 * np.pi * turn / turns
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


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


def projected_to_local_planes(points: np.ndarray, neighbours: int) -> np.ndarray:
    """Each point moved onto the least-squares plane of its `neighbours` nearest points
    (itself included): a surface with depth noise, such as a multi-view stereo one, comes
    out as one thin layer. A convex hull takes the outermost points of a noisy shell, so a
    rock's volume grows with the noise (simulated UAV orbits: +22% at 2.8 mm of noise). The
    first step of a moving-least-squares projection (PCL's MLS, polynomial order 1); by
    hand because Open3D has no MLS and its normals come without the neighbourhood centroid."""
    from scipy.spatial import cKDTree

    points = np.asarray(points, np.float64).reshape(-1, 3)
    if neighbours < 3 or len(points) <= neighbours:
        return points
    tree = cKDTree(points)
    projected = np.empty_like(points)
    # in chunks: a neighbourhood array of a 200k-point rock at 40 neighbours would be ~200 MB
    for start in range(0, len(points), _PROJECTION_CHUNK):
        chunk = points[start:start + _PROJECTION_CHUNK]
        neighbourhood = points[tree.query(chunk, neighbours)[1]]
        centroid = neighbourhood.mean(axis=1)
        offsets = neighbourhood - centroid[:, None]
        _, vectors = np.linalg.eigh(np.einsum("nki,nkj->nij", offsets, offsets))
        normal = vectors[:, :, 0]                 # the smallest spread's direction
        projected[start:start + len(chunk)] = chunk - np.sum((chunk - centroid) * normal, axis=1,
                                                             keepdims=True) * normal
    return projected


_PROJECTION_CHUNK = 20_000


STRAY_STD_RATIO = 2.0


def measure_completed(points: np.ndarray, observed: np.ndarray | None = None, *,
                      std_ratio: float = STRAY_STD_RATIO) -> Morphology3D:
    """3D morphology (agg_core, convex hull surface) of a completed rock cloud, less its
    stray points (beyond `std_ratio` sigmas, without_stray_points), and with the `observed`
    points it was completed from when given: they lie on the rock, where the network's output
    is a smoothed guess (Chamfer training pulls it in from edges and tips), so they keep the
    hull from coming out thin on the seen side."""
    return morphology_of_points(measured_points(points, observed, std_ratio=std_ratio))


def measured_points(points: np.ndarray, observed: np.ndarray | None = None, *,
                    std_ratio: float = STRAY_STD_RATIO) -> np.ndarray:
    """The points `measure_completed` takes the hull of: the completion less its strays, with
    the observed points."""
    kept = without_stray_points(points, std_ratio=std_ratio)
    if observed is not None and len(observed):
        kept = np.concatenate([kept, np.asarray(observed, np.float64).reshape(-1, 3)])
    return kept
