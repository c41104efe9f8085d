"""Conveyor rig for individual rocks (seed ch. 4): one rock at a time on a blue belt, seen
by top, front and side cameras that are only roughly orthogonal and at unequal distances,
a white 1.5 in. calibration ball in view, each rock imaged in three random re-orientations
(dropped onto the belt and come to rest), with its true volume and mass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from agg_capture.core.particles import Particle
from agg_capture.core.references import calibration_ball
from agg_capture.core.sensors import Camera, RenderStyle, SceneGeometry, render
from agg_capture.core.stockpile import settle_single

__all__ = ["ConveyorRig", "ConveyorView", "image_rock"]

BELT_BLUE = (0.06, 0.16, 0.45)


@dataclass(frozen=True)
class ConveyorRig:
    width: int = 800
    height: int = 600
    fov_deg: float = 24.0
    distances_m: tuple[float, float, float] = (0.9, 1.15, 0.8)    # top, front, side: unequal
    angle_jitter_deg: float = 6.0                                   # off orthogonal
    ball_position_m: tuple[float, float] = (-0.12, 0.10)

    def cameras(self, rng: np.random.Generator) -> list[Camera]:
        # front and side look down about 25 degrees, so the belt fills their background
        directions = {"top": np.array([0.0, 0.0, 1.0]), "front": np.array([0.0, -1.0, 0.47]),
                      "side": np.array([1.0, 0.0, 0.47])}
        cameras = []
        for (name, direction), distance in zip(directions.items(), self.distances_m):
            tilt = Rotation.from_rotvec(rng.normal(0, np.radians(self.angle_jitter_deg) / 2, size=3))
            direction = tilt.apply(direction / np.linalg.norm(direction))
            eye = direction * distance + np.array([0, 0, 0.06])
            target = np.array([0.0, 0.0, 0.06]) + rng.normal(0, 0.01, size=3)
            if name == "top":
                eye = eye + np.array([0.0, 0.001, 0.0])  # avoid a degenerate look-at straight down
            cameras.append(Camera.from_fov(self.width, self.height, self.fov_deg, eye, target, name=name))
        return cameras


@dataclass
class ConveyorView:
    """One re-orientation of one rock: images per camera and the truth."""

    particle_id: str
    orientation_index: int
    cameras: list[Camera]
    rgb: list[np.ndarray]          # (H, W, 3) uint8 per camera
    masks: list[np.ndarray]        # (H, W) int32: 1 rock, 1000 ball, 0 belt/backdrop
    rotation: np.ndarray
    translation: np.ndarray
    volume_m3: float
    mass_kg: float
    ball_diameter_m: float


def image_rock(particle: Particle, rig: ConveyorRig, rng: np.random.Generator, *, orientations: int = 3,
               faces: int = 2000) -> list[ConveyorView]:
    """Image one rock in `orientations` random rest poses with the rig's three cameras."""
    ball = calibration_ball((*rig.ball_position_m, 0.0381 / 2), diameter_m=0.0381, colour="white")
    views = []
    vertices, triangles = particle.lod(faces)
    for index in range(orientations):
        rotation, translation = settle_single(particle, Rotation.random(random_state=int(rng.integers(2**31))).as_matrix())
        translation = translation - np.array([translation[0], translation[1], 0.0])   # centre on the belt
        geometry = SceneGeometry(ground_albedo=BELT_BLUE, ground_texture=0.08)
        geometry.meshes.append((vertices @ rotation.T + translation, triangles, 1,
                                np.array([0.74, 0.70, 0.60]) * rng.uniform(0.8, 1.1)))
        geometry.meshes.extend(ball.meshes)
        cameras = rig.cameras(rng)
        style = RenderStyle.random(rng)
        outputs = [render(geometry, camera, style, rng) for camera in cameras]
        views.append(ConveyorView(particle.particle_id, index, cameras, [o["rgb"] for o in outputs],
                                  [o["instance"] for o in outputs], rotation, translation,
                                  particle.morphology.volume_m3, particle.mass_kg, ball.size_m))
    return views
