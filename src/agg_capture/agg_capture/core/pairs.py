"""Partial-complete shape pairs by varying-visibility, varying-view raycasting (seed ch. 9).

16 virtual sensors sit evenly on a sphere of 5x the particle's equivalent radius around
its centroid. Each casts a disk of rays towards the centroid, on the plane perpendicular
to its view direction, in rings of constant arc spacing covering 150% of the particle's
largest half-extent. All 16 together observe the complete shape; a partial view is what
N = 3..9 neighbouring sensors see (a cap of the sphere: the sensors on the open side of a
stockpile). M = 16 random orientations of the particle give the varying views. Partial
clouds are resampled to 2,048 points and complete ones to 16,384 (farthest point sampling).
The split is by shape: test shapes are never seen in training; validation uses the
training shapes in held-out orientations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
from agg_core.directions import fibonacci_directions
from agg_core.pointsampling import resample_points
from scipy.spatial.transform import Rotation

from agg_capture.core.particles import Particle

__all__ = ["PairConfig", "ShapePair", "disk_rays", "sensor_positions", "shape_pairs", "split_by_shape"]


@dataclass(frozen=True)
class PairConfig:
    sensors: int = 16
    radius_factor: float = 5.0            # sensor sphere radius / equivalent radius
    visibility_levels: tuple[int, ...] = (3, 4, 5, 6, 7, 8, 9)
    orientations: int = 16
    disk_factor: float = 1.5              # disk radius / largest half-extent
    spacing_factor: float = 1 / 25        # arc and ring spacing / equivalent radius (0.2 cm at 5 cm)
    partial_points: int = 2048
    complete_points: int = 16384


@dataclass
class ShapePair:
    particle_id: str
    orientation: int
    visibility: int                        # active sensors (16 = complete)
    partial: np.ndarray                    # (2048, 3) float32 m, particle centroid at the origin
    complete: np.ndarray                   # (16384, 3) float32 m, same frame
    rotation: np.ndarray                   # (3, 3) the orientation applied to the library mesh
    visible_fraction: float                # partial hits / complete hits before resampling


def sensor_positions(count: int, radius: float) -> np.ndarray:
    """Evenly spread points on a sphere (Fibonacci lattice), (count, 3)."""
    return radius * fibonacci_directions(count)


def disk_rays(sensor: np.ndarray, centre: np.ndarray, disk_radius: float, spacing: float) -> np.ndarray:
    """Rays (K, 6) from the sensor to endpoints on concentric rings of a disk through the
    centre, perpendicular to the view, with constant arc spacing (seed eqs. raydisk-1..3)."""
    normal = sensor - centre
    normal /= np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    endpoints = [centre[None, :]]
    for radius in np.arange(spacing, disk_radius + 1e-12, spacing):
        count = int(np.floor(2 * np.pi / (spacing / radius)))
        theta = np.arange(count) * (2 * np.pi / count)
        endpoints.append(centre + radius * (np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * v))
    endpoints = np.concatenate(endpoints)
    directions = endpoints - sensor
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return np.concatenate([np.broadcast_to(sensor, directions.shape), directions], axis=1)


def shape_pairs(particle: Particle, config: PairConfig, rng: np.random.Generator) -> list[ShapePair]:
    """All (orientation, visibility) pairs of one particle."""
    equivalent_radius = particle.morphology.equivalent_spherical_diameter_m / 2
    spacing = equivalent_radius * config.spacing_factor
    sensors = sensor_positions(config.sensors, config.radius_factor * equivalent_radius)
    pairs = []
    for orientation in range(config.orientations):
        rotation = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
        vertices = particle.vertices @ rotation.T
        vertices = vertices - vertices.mean(axis=0)
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(vertices.astype(np.float32), particle.faces.astype(np.uint32))
        disk_radius = config.disk_factor * float(np.abs(vertices).max())
        hits_per_sensor = []
        for sensor in sensors:
            rays = disk_rays(sensor, np.zeros(3), disk_radius, spacing).astype(np.float32)
            t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
            hit = np.isfinite(t)
            hits_per_sensor.append(rays[hit, :3] + rays[hit, 3:] * t[hit, None])
        complete_raw = np.concatenate(hits_per_sensor)
        complete = resample_points(complete_raw, config.complete_points, rng)
        for visibility in config.visibility_levels:
            open_side = rng.normal(size=3)
            open_side /= np.linalg.norm(open_side)
            active = np.argsort(-(sensors @ open_side))[:visibility]   # a cap of neighbouring sensors
            partial_raw = np.concatenate([hits_per_sensor[i] for i in active])
            pairs.append(ShapePair(particle.particle_id, orientation, visibility,
                                   resample_points(partial_raw, config.partial_points, rng), complete, rotation,
                                   len(partial_raw) / max(len(complete_raw), 1)))
    return pairs


def split_by_shape(particle_ids: list[str], rng: np.random.Generator, *, test_fraction: float = 0.15,
                   orientations: int = 16, val_orientations: int = 2) -> dict[str, dict]:
    """{'test': shapes never trained on, 'train'/'val': the other shapes, split by orientation}."""
    ids = sorted(particle_ids)
    order = rng.permutation(len(ids))
    test_count = max(1, int(round(len(ids) * test_fraction))) if len(ids) > 1 else 0
    test = sorted(ids[i] for i in order[:test_count])
    known = sorted(ids[i] for i in order[test_count:])
    val_orients = sorted(int(o) for o in rng.choice(orientations, size=val_orientations, replace=False))
    return {"test": {"shapes": test, "orientations": list(range(orientations))},
            "train": {"shapes": known, "orientations": [o for o in range(orientations) if o not in val_orients]},
            "val": {"shapes": known, "orientations": val_orients}}
