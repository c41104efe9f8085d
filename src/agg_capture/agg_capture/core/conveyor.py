"""Three-camera rig for individual rocks (seed ch. 4, like the E-UIAIA analyser): one rock at
a time on a blue belt in front of blue backdrop boards, seen by top, front and side cameras
that are only roughly orthogonal, at unequal distances.

A session follows the seed's field procedure (sec. 3.2.1): the cameras are set up once, a
white 1.5 in. calibration ball is captured at the measurement spot first, then the rock is
placed on the same spot and imaged in three random re-orientations (dropped onto the belt,
come to rest). Each triplet is lit by sun (hard cast shadows, shading) or shade (diffuse).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from agg_core.rig import CONVEYOR_BALL_DIAMETER_M, THREE_VIEW_AXES
from scipy.spatial.transform import Rotation

from agg_capture.core.particles import Particle
from agg_capture.core.references import calibration_ball
from agg_capture.core.sensors import Camera, RenderStyle, SceneGeometry, render
from agg_capture.core.stockpile import settle_single

__all__ = ["BELT_BLUE", "ConveyorRig", "RockSession", "Triplet", "VIEW_AXES", "image_rock", "triplet_light"]

BELT_BLUE = (0.06, 0.16, 0.45)
BACKDROP_BLUE = (0.05, 0.20, 0.52)
#: rock albedos: tan dolomite, grey limestone, reddish granite, dark basalt
ROCK_ALBEDOS = ((0.74, 0.70, 0.60), (0.55, 0.57, 0.60), (0.62, 0.48, 0.42), (0.30, 0.30, 0.31))
#: the cameras are placed to the shared three-view layout
VIEW_AXES = THREE_VIEW_AXES


@dataclass(frozen=True)
class ConveyorRig:
    width: int = 1024
    height: int = 768
    fov_deg: float = 16.0
    distances_m: tuple[float, float, float] = (1.4, 1.6, 1.3)    # top, front, side: unequal
    elevation_deg: float = 1.5                                     # front and side look very slightly down
    angle_jitter_deg: float = 3.0                                  # off orthogonal (azimuth, elevation)
    backdrop_offset_m: float = 0.5                                 # boards behind the spot, front and side
    ball_diameter_m: float = CONVEYOR_BALL_DIAMETER_M              # 1.5 in. white ball

    def cameras(self, rng: np.random.Generator) -> list[Camera]:
        """Top, front, side. Each is off its nominal direction by about angle_jitter_deg in
        azimuth and elevation; front and side never drop below the belt's plane."""
        jitter = np.radians(self.angle_jitter_deg)
        nominal = {"top": (0.0, np.pi / 2), "front": (-np.pi / 2, np.radians(self.elevation_deg)),
                   "side": (0.0, np.radians(self.elevation_deg))}
        cameras = []
        centre = np.array([0.0, 0.0, 0.04])
        for (name, (azimuth, elevation)), distance in zip(nominal.items(), self.distances_m):
            if name == "top":
                tilt, heading = abs(rng.normal(0, jitter)), rng.uniform(0, 2 * np.pi)
                direction = np.array([np.sin(tilt) * np.cos(heading), np.sin(tilt) * np.sin(heading), np.cos(tilt)])
            else:
                azimuth = azimuth + rng.normal(0, jitter)
                elevation = float(np.clip(elevation + rng.normal(0, jitter / 2), np.radians(0.5), np.radians(45)))
                direction = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                                      np.sin(elevation)])
            eye = centre + direction * distance
            target = centre + rng.normal(0, 0.008, size=3)
            # the top camera's image is upright with +y (across the belt) at the top
            up = (0.0, 1.0, 0.0) if name == "top" else (0.0, 0.0, 1.0)
            cameras.append(Camera.from_fov(self.width, self.height, self.fov_deg, eye, target, name=name, up=up))
        return cameras

    def backdrop(self) -> list[tuple[np.ndarray, np.ndarray, int, np.ndarray]]:
        """Two vertical boards (label 0, background): behind the spot for the front camera
        (y = +offset) and for the side camera (x = -offset)."""
        d, half, top = self.backdrop_offset_m, 1.5, 1.2
        quads = (np.array([[-half, d, 0], [half, d, 0], [half, d, top], [-half, d, top]]),
                 np.array([[-d, -half, 0], [-d, half, 0], [-d, half, top], [-d, -half, top]]))
        faces = np.array([[0, 1, 2], [0, 2, 3]])
        return [(quad, faces, 0, np.asarray(BACKDROP_BLUE)) for quad in quads]


@dataclass
class Triplet:
    """Top, front and side images of the spot, with the truth masks (1 rock, 1000 ball,
    0 belt/backdrop)."""

    kind: str                      # "calibration" (ball alone) or "rock"
    orientation_index: int         # -1 for the calibration triplet
    light: str                     # "sun" or "shade"
    rgb: list[np.ndarray]          # (H, W, 3) uint8 per camera
    masks: list[np.ndarray]        # (H, W) int32
    rotation: np.ndarray | None = None
    translation: np.ndarray | None = None


@dataclass
class RockSession:
    particle_id: str
    cameras: list[Camera]
    calibration: Triplet
    triplets: list[Triplet]
    volume_m3: float
    mass_kg: float
    ball_diameter_m: float


def triplet_light(rng: np.random.Generator) -> tuple[str, RenderStyle]:
    """Sun (60%: hard shadows on rock and belt) or shade (diffuse light only). The cameras
    auto-expose for the lit belt, give or take 25%, as a phone or machine camera would."""
    style = RenderStyle.random(rng)
    light = "sun"
    if rng.uniform() >= 0.6:
        light = "shade"
        style = replace(style, sun_intensity=float(rng.uniform(0.0, 0.15)), ambient=float(rng.uniform(0.55, 0.85)))
    sun_height = max(0.0, -float(style.sun_direction[2]) / float(np.linalg.norm(style.sun_direction)))
    belt_luminance = 0.2126 * BELT_BLUE[0] + 0.7152 * BELT_BLUE[1] + 0.0722 * BELT_BLUE[2]
    irradiance = style.sun_intensity * sun_height + style.ambient
    exposure = 0.15 / (belt_luminance * irradiance) * rng.uniform(0.75, 1.25)
    return light, replace(style, exposure=float(exposure))


def image_rock(particle: Particle, rig: ConveyorRig, rng: np.random.Generator, *, orientations: int = 3,
               faces: int = 2000) -> RockSession:
    """One session: the calibration ball alone at the spot, then the rock in `orientations`
    random rest poses at the same spot, all seen by the same three cameras."""
    cameras = rig.cameras(rng)
    ball = calibration_ball((0.0, 0.0, rig.ball_diameter_m / 2), diameter_m=rig.ball_diameter_m, colour="white")

    def shoot(meshes) -> tuple[str, list[np.ndarray], list[np.ndarray]]:
        geometry = SceneGeometry(ground_albedo=BELT_BLUE, ground_texture=0.08)
        geometry.meshes.extend(rig.backdrop())
        geometry.meshes.extend(meshes)
        light, style = triplet_light(rng)
        outputs = [render(geometry, camera, style, rng) for camera in cameras]
        return light, [o["rgb"] for o in outputs], [o["instance"] for o in outputs]

    light, rgb, masks = shoot(list(ball.meshes))
    calibration = Triplet("calibration", -1, light, rgb, masks)
    vertices, triangles = particle.lod(faces)
    albedo = np.asarray(ROCK_ALBEDOS[int(rng.integers(len(ROCK_ALBEDOS)))]) * rng.uniform(0.85, 1.1)
    triplets = []
    for index in range(orientations):
        rotation, translation = settle_single(particle, Rotation.random(random_state=int(rng.integers(2**31))).as_matrix())
        # the rock's centroid on the spot, give or take how the operator put it down
        centroid = (particle.vertices @ rotation.T).mean(axis=0)
        translation = np.array([-centroid[0], -centroid[1], translation[2]]) + np.r_[rng.normal(0, 0.005, 2), 0.0]
        light, rgb, masks = shoot([(vertices @ rotation.T + translation, triangles, 1, albedo)])
        triplets.append(Triplet("rock", index, light, rgb, masks, rotation, translation))
    return RockSession(particle.particle_id, cameras, calibration, triplets, particle.morphology.volume_m3,
                       particle.mass_kg, rig.ball_diameter_m)
