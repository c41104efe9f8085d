"""One stockpile cloud in, every visible rock as its own instance out (no ROS): the finite
points within the rig's range kept (the rest counted), a cloud over the point budget
voxel-thinned to it (the per-cloud time budget: segmenting time grows with points),
optionally the ground removed (RANSAC plane) and the density
normalised (voxel thinning to a target points per square metre, as the seed prepares its
clouds), the segmenter run, labels carried back to every input point (nearest kept point)
and each instance's oriented box (Open3D)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import open3d as o3d
from agg_core.cloudprep import density_voxel_m, remove_ground, thin_to_count, thin_to_density
from scipy.spatial import cKDTree

__all__ = ["CloudConfig", "CloudSegmentation", "RockInstance", "density_voxel_m", "segment_cloud"]


@dataclass(frozen=True)
class CloudConfig:
    remove_ground: bool = False
    ground_distance_m: float = 0.01
    density_per_m2: float = 0.0          # 0: keep the density the cloud comes with
    min_points: int = 30                 # fewer finite points: nothing to segment (diagnosed)
    # points farther than this from the cloud's frame origin are a driver's garbage, not a
    # rig's (LiDAR and photogrammetry rigs here span at most a few hundred metres)
    max_range_m: float = 1000.0
    # more points are voxel-thinned to at most this many (labels carried back to all): the
    # segmenter's time and memory grow with its points (docs/reliability.md: the budget's time)
    point_budget: int = 500_000

    def __post_init__(self):
        if not self.ground_distance_m > 0:
            raise ValueError(f"ground_distance_m={self.ground_distance_m}: must be positive")
        if not self.density_per_m2 >= 0:
            raise ValueError(f"density_per_m2={self.density_per_m2}: must be 0 (off) or positive")
        if not self.max_range_m > 0:
            raise ValueError(f"max_range_m={self.max_range_m}: must be positive")
        if self.point_budget < self.min_points:
            raise ValueError(f"point_budget={self.point_budget}: must be at least {self.min_points}")


@dataclass
class RockInstance:
    id: int
    score: float
    point_indices: np.ndarray            # into the input cloud
    centre_m: np.ndarray
    rotation: np.ndarray                 # (3, 3) box axes as columns
    size_m: np.ndarray                   # full edge lengths along those axes


@dataclass
class CloudSegmentation:
    labels: np.ndarray                   # (N,) per input point: 0 ground/unassigned/invalid, else instance id
    instances: list[RockInstance]
    points_in: int
    points_finite: int
    points_segmented: int                # after ground removal and thinning
    problems: list[str] = field(default_factory=list)


def segment_cloud(xyz: np.ndarray, segmenter, config: CloudConfig = CloudConfig()) -> CloudSegmentation:
    xyz = np.asarray(xyz, np.float64).reshape(-1, 3)
    labels = np.zeros(len(xyz), np.int64)
    finite = np.nonzero(np.isfinite(xyz).all(axis=1))[0]
    result = CloudSegmentation(labels, [], len(xyz), len(finite), 0)
    if len(finite) < len(xyz):
        result.problems.append(f"{len(xyz) - len(finite)} of {len(xyz)} points not finite (NaN or inf), left out")
    in_range = finite[np.all(np.abs(xyz[finite]) <= config.max_range_m, axis=1)]
    if len(in_range) < len(finite):
        result.problems.append(f"{len(finite) - len(in_range)} of {len(xyz)} points farther than max_range_m = "
                               f"{config.max_range_m:g} m from the frame origin, left out")
    if len(in_range) < config.min_points:
        result.problems.append(f"{len(in_range)} usable points, fewer than the {config.min_points} needed to segment")
        return result
    kept = in_range
    if config.remove_ground:
        kept = kept[remove_ground(xyz[kept], config.ground_distance_m)]
    work = kept
    if len(work) > config.point_budget:
        within, voxel_m = thin_to_count(xyz[work], config.point_budget)
        result.problems.append(f"{len(work)} points over the budget of {config.point_budget}: voxel-thinned to "
                               f"{len(within)} at {voxel_m * 1000:.1f} mm (labels carried back to every point)")
        work = work[within]
    if config.density_per_m2 > 0:
        work = work[thin_to_density(xyz[work], config.density_per_m2)]   # one point per occupied cell
    result.points_segmented = len(work)
    if len(work) < config.min_points:
        result.problems.append(f"{len(work)} points left after ground removal/thinning, fewer than {config.min_points}")
        return result
    if hasattr(segmenter, "instances"):
        work_labels, scores = segmenter.instances(xyz[work])
    else:
        work_labels = segmenter.segment(xyz[work])
        scores = np.ones(int(work_labels.max(initial=0)))
    labels[work] = work_labels
    if len(work) < len(kept):            # thinned: every kept point takes its nearest segmented point's label
        rest = np.setdiff1d(kept, work, assume_unique=True)
        _, nearest = cKDTree(xyz[work]).query(xyz[rest])
        labels[rest] = work_labels[nearest]
    result.labels = labels
    for instance_id in range(1, int(labels.max(initial=0)) + 1):
        indices = np.nonzero(labels == instance_id)[0]
        if len(indices) < 4:
            continue
        centre, rotation, size = _oriented_box(xyz[indices])
        result.instances.append(RockInstance(instance_id, float(scores[instance_id - 1]) if instance_id <= len(scores)
                                             else 1.0, indices, centre, rotation, size))
    return result


def _oriented_box(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    try:
        box = o3d.geometry.OrientedBoundingBox.create_from_points(o3d.utility.Vector3dVector(points))
        rotation = np.array(box.R)
        if np.linalg.det(rotation) < 0:          # a proper rotation for the message's quaternion
            rotation[:, 2] *= -1
        return np.asarray(box.center), rotation, np.asarray(box.extent)
    except RuntimeError:      # coplanar or too few distinct points: the axis-aligned box
        low, high = points.min(axis=0), points.max(axis=0)
        return (low + high) / 2, np.eye(3), high - low
