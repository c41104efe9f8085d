"""Simulated sensors by raycasting (Open3D RaycastingScene), seed ch. 7 "Synthetic Data
Generation with Ground Truth Labels".

World frame: z up, ground plane z = 0, ROI centred on the origin, metres. Geometry ids of
the raycasting scene map to labels: 0 ground, 1..N rock instances, N+1.. scale references.

LiDARs follow the seed's multi-view layout: a ring of N1 LiDARs at height H1 on radius
r1 * (half ROI diagonal), a wider ring of N2 at H2 on r2 * (half diagonal), one LiDAR above
the centre at H1; each casts rays at a grid over 120% of the ROI with 2 cm spacing, so
every point carries the LiDAR that saw it and the instance it hit.

Cameras are pinholes (OpenCV convention: x right, y down, z forward). A render is RGB with
Lambert shading under a directional sun with cast shadows (secondary rays), sky ambient,
procedural rock albedo and texture, a textured ground, then exposure, colour cast, blur
and noise randomisation; with it come the instance mask and the depth map (m, along z).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import cv2
import numpy as np
import open3d as o3d

__all__ = [
    "LIDAR_FACES",
    "RENDER_FACES",
    "geometry_from_pile",
    "Camera",
    "LidarRig",
    "RenderStyle",
    "SceneGeometry",
    "camera_ring",
    "handheld_path",
    "look_at",
    "render",
    "scan_lidars",
    "uav_orbit",
    "unoccluded_pixels",
]

# Rock albedos (linear RGB): white to yellowish dolomite, bluish-grey limestone (seed ch. 3, 6)
ROCK_PALETTES = {
    "dolomite": ((0.78, 0.74, 0.64), (0.70, 0.62, 0.45)),
    "limestone": ((0.55, 0.58, 0.62), (0.42, 0.46, 0.52)),
}
GROUND_ALBEDO = (0.33, 0.29, 0.24)


@dataclass
class SceneGeometry:
    """Meshes to raycast. Each entry: vertices (N, 3) m, faces (M, 3), label, albedo (3,)."""

    meshes: list[tuple[np.ndarray, np.ndarray, int, np.ndarray]] = field(default_factory=list)
    ground_size_m: float = 20.0
    ground: bool = True
    ground_albedo: tuple[float, float, float] = GROUND_ALBEDO
    ground_texture: float = 0.45   # texture contrast of the ground (0: flat colour, e.g. a belt)

    def build(self) -> tuple[o3d.t.geometry.RaycastingScene, np.ndarray, np.ndarray]:
        """The raycasting scene, label per geometry id, albedo per geometry id."""
        scene = o3d.t.geometry.RaycastingScene()
        labels, albedos = [], []
        if self.ground:
            half = self.ground_size_m / 2
            vertices = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]], np.float32)
            scene.add_triangles(vertices, np.array([[0, 1, 2], [0, 2, 3]], np.uint32))
            labels.append(0)
            albedos.append(tuple(self.ground_albedo))
        for vertices, faces, label, albedo in self.meshes:
            scene.add_triangles(np.asarray(vertices, np.float32), np.asarray(faces, np.uint32))
            labels.append(label)
            albedos.append(tuple(albedo))
        return scene, np.asarray(labels, np.int32), np.asarray(albedos, np.float32)


#: LiDAR scans use the 500-face level of detail: its faces (about 7 mm across on a 4 in.
#: rock) are finer than the 2 cm ray grid, and it casts fastest.
LIDAR_FACES = 500
#: Camera renders use the full 2,000-face meshes.
RENDER_FACES = 2000


def geometry_from_pile(scene, *, faces: int, palette: str = "dolomite",
                       rng: np.random.Generator | None = None) -> SceneGeometry:
    """SceneGeometry of a PileScene: each instance labelled with its instance id and an
    albedo drawn between its palette's two end colours."""
    rng = rng or np.random.default_rng(0)
    if palette not in ROCK_PALETTES:
        raise ValueError(f"unknown palette {palette!r} (known: {', '.join(ROCK_PALETTES)})")
    light, dark = (np.asarray(c) for c in ROCK_PALETTES[palette])
    geometry = SceneGeometry()
    for index, instance in enumerate(scene.instances):
        vertices, triangles = scene.instance_mesh(index, faces=faces)
        mix = rng.uniform()
        geometry.meshes.append((vertices, triangles, instance.instance_id, light * (1 - mix) + dark * mix))
    return geometry


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """Camera-to-world rotation (3, 3), columns = camera x (right), y (down), z (forward)."""
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:  # looking straight down: pick any right
        right = np.cross(forward, np.array([0.0, 1.0, 0.0]))
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return np.stack([right, down, forward], axis=1)


@dataclass(frozen=True)
class Camera:
    """Pinhole camera. k: (3, 3) px; rotation: camera-to-world (3, 3); position: (3,) m."""

    width: int
    height: int
    k: np.ndarray
    rotation: np.ndarray
    position: np.ndarray
    name: str = "camera"

    @staticmethod
    def from_fov(width: int, height: int, horizontal_fov_deg: float, eye, target, name: str = "camera",
                 up=(0.0, 0.0, 1.0)) -> Camera:
        """`up`: the world direction that appears upwards in the image."""
        fx = width / 2 / np.tan(np.radians(horizontal_fov_deg) / 2)
        k = np.array([[fx, 0, width / 2], [0, fx, height / 2], [0, 0, 1.0]])
        return Camera(width, height, k, look_at(np.asarray(eye, float), np.asarray(target, float), np.asarray(up, float)),
                      np.asarray(eye, float), name)

    @property
    def world_to_camera(self) -> np.ndarray:
        """(4, 4) extrinsic matrix [R^T | -R^T t]."""
        matrix = np.eye(4)
        matrix[:3, :3] = self.rotation.T
        matrix[:3, 3] = -self.rotation.T @ self.position
        return matrix

    def rays(self) -> np.ndarray:
        """(H, W, 6) float32: origin and unit direction per pixel centre."""
        u, v = np.meshgrid(np.arange(self.width) + 0.5, np.arange(self.height) + 0.5)
        pixels = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(self.k).T
        directions = pixels @ self.rotation.T
        directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
        origins = np.broadcast_to(self.position, directions.shape)
        return np.concatenate([origins, directions], axis=-1).astype(np.float32)


def camera_ring(count: int, height_m: float, radius_m: float, *, width: int = 1024, height: int = 768,
                fov_deg: float = 60.0, target=(0.0, 0.0, 0.0), phase: float = 0.0) -> list[Camera]:
    """Seed eq. "cam-pos": N cameras evenly on a ring, looking at the ROI centre."""
    cameras = []
    for i in range(count):
        angle = phase + 2 * np.pi * i / count
        eye = np.array([radius_m * np.cos(angle), radius_m * np.sin(angle), height_m])
        cameras.append(Camera.from_fov(width, height, fov_deg, eye, target, name=f"ring_{i:02d}"))
    return cameras


def uav_orbit(heights_m: tuple[float, ...], radius_m: float, per_orbit: int, **kwargs) -> list[Camera]:
    """A UAV orbiting the pile at several heights, camera on a gimbal aimed at the centre."""
    cameras = []
    for level, h in enumerate(heights_m):
        for camera in camera_ring(per_orbit, h, radius_m, phase=level * np.pi / per_orbit, **kwargs):
            cameras.append(Camera(camera.width, camera.height, camera.k, camera.rotation, camera.position,
                                  name=f"uav_h{level}_{camera.name[-2:]}"))
    return cameras


def handheld_path(count: int, radius_m: float, rng: np.random.Generator, *, eye_height_m: float = 1.6,
                  **kwargs) -> list[Camera]:
    """A person walking around the pile: hand-held height and aim jitter, uneven steps."""
    angles = np.sort(rng.uniform(0, 2 * np.pi, size=count))
    cameras = []
    for i, angle in enumerate(angles):
        r = radius_m * rng.uniform(0.85, 1.15)
        eye = np.array([r * np.cos(angle), r * np.sin(angle), eye_height_m + rng.normal(0, 0.08)])
        target = np.array([*rng.normal(0, 0.1 * radius_m, size=2), rng.uniform(0.0, 0.3)])
        base = Camera.from_fov(kwargs.get("width", 1024), kwargs.get("height", 768), kwargs.get("fov_deg", 65.0),
                               eye, target, name=f"hand_{i:02d}")
        cameras.append(base)
    return cameras


@dataclass(frozen=True)
class LidarRig:
    """Seed defaults: L = 2 m, N1 = 6 at H1 = 1.5 m, r1 = 0.7; N2 = 8 at H2 = 1.0 m, r2 = 1.5;
    one on top at H1; rays at a 2 cm grid over 120% of the ROI."""

    roi_m: float = 2.0
    n1: int = 6
    h1_m: float = 1.5
    r1: float = 0.7
    n2: int = 8
    h2_m: float = 1.0
    r2: float = 1.5
    top: bool = True
    grid_spacing_m: float = 0.02
    coverage: float = 1.2

    def positions(self) -> np.ndarray:
        half_diagonal = np.sqrt(2 * self.roi_m**2) / 2
        points = []
        for count, height, factor in ((self.n1, self.h1_m, self.r1), (self.n2, self.h2_m, self.r2)):
            for i in range(count):
                angle = 2 * np.pi * i / count
                points.append([factor * half_diagonal * np.cos(angle), factor * half_diagonal * np.sin(angle), height])
        if self.top:
            points.append([0.0, 0.0, self.h1_m])
        return np.asarray(points)

    def sensor_poses(self) -> np.ndarray:
        """(L, 4, 4) map-from-scanner transforms, one frame per LiDAR as a real rig has them
        (REP 103: x forward, towards the ROI's centre on the ground; y left; z up, or for a
        scanner looking straight down, z along the map's x axis)."""
        poses = []
        for position in self.positions():
            forward = -position / np.linalg.norm(position)
            up_hint = np.array([0.0, 0.0, 1.0]) if abs(forward[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
            left = np.cross(up_hint, forward)
            left /= np.linalg.norm(left)
            pose = np.eye(4)
            pose[:3, :3] = np.stack([forward, left, np.cross(forward, left)], axis=1)
            pose[:3, 3] = position
            poses.append(pose)
        return np.asarray(poses)

    def targets(self) -> np.ndarray:
        half = self.roi_m * self.coverage / 2
        axis = np.arange(-half, half + 1e-9, self.grid_spacing_m)
        x, y = np.meshgrid(axis, axis)
        return np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)


def scan_lidars(geometry: SceneGeometry, rig: LidarRig, rng: np.random.Generator | None = None,
                *, range_noise_m: float = 0.0, include_ground: bool = True) -> dict[str, np.ndarray]:
    """Cast every LiDAR's rays; returns arrays of the hits:
    xyz (N, 3) float32 m, rgb (N, 3) uint8, lidar_id (N,) uint16, instance_id (N,) int32
    (0 = ground), plus rays_cast (int)."""
    scene, labels, albedos = geometry.build()
    positions, targets = rig.positions(), rig.targets()
    directions = targets[None, :, :] - positions[:, None, :]                  # (L, G, 3)
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    origins = np.broadcast_to(positions[:, None, :], directions.shape)
    rays = np.concatenate([origins, directions], axis=-1).reshape(-1, 6).astype(np.float32)
    hits = scene.cast_rays(o3d.core.Tensor(rays))
    t = hits["t_hit"].numpy()
    geometry_ids = hits["geometry_ids"].numpy()
    valid = np.isfinite(t)
    if rng is not None and range_noise_m > 0:
        t = t + rng.normal(0, range_noise_m, size=t.shape).astype(np.float32)
    xyz = rays[:, :3] + rays[:, 3:] * t[:, None]
    instance = np.where(valid, labels[np.minimum(geometry_ids, len(labels) - 1)], -1)
    keep = valid & ((instance != 0) | include_ground)
    lidar_id = np.repeat(np.arange(len(positions), dtype=np.uint16), len(targets))
    shade = np.clip(np.abs(np.einsum("ij,ij->i", hits["primitive_normals"].numpy(), rays[:, 3:])), 0.2, 1.0)
    rgb = np.clip(albedos[np.minimum(geometry_ids, len(albedos) - 1)] * shade[:, None] * 255 * 1.2, 0, 255)
    return {"xyz": xyz[keep].astype(np.float32), "rgb": rgb[keep].astype(np.uint8),
            "lidar_id": lidar_id[keep], "instance_id": instance[keep].astype(np.int32), "rays_cast": len(rays)}


@dataclass(frozen=True)
class RenderStyle:
    """Lighting and camera randomisation of one render (draw with RenderStyle.random)."""

    sun_direction: tuple[float, float, float] = (0.4, 0.3, -0.87)   # towards the ground
    sun_intensity: float = 1.3
    ambient: float = 0.3
    exposure: float = 1.0
    colour_cast: tuple[float, float, float] = (1.0, 1.0, 1.0)
    blur_sigma_px: float = 0.0
    noise_sigma: float = 0.01
    texture_scale_m: float = 0.02
    seed: int = 0
    texture_contrast: float = 0.2        # rock albedo varies by +-this (grain, weathering)

    @staticmethod
    def random(rng: np.random.Generator) -> RenderStyle:
        elevation = np.radians(rng.uniform(25, 75))
        azimuth = rng.uniform(0, 2 * np.pi)
        sun = -np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
        return RenderStyle(sun_direction=tuple(sun), sun_intensity=float(rng.uniform(0.9, 1.6)),
                           ambient=float(rng.uniform(0.2, 0.45)), exposure=float(rng.uniform(0.75, 1.15)),
                           colour_cast=tuple(rng.uniform(0.9, 1.1, size=3)), blur_sigma_px=float(rng.uniform(0, 1.2)),
                           noise_sigma=float(rng.uniform(0.003, 0.025)), texture_scale_m=float(rng.uniform(0.01, 0.04)),
                           seed=int(rng.integers(2**31)))

    def next_exposure(self, rng: np.random.Generator) -> RenderStyle:
        """The same scene a moment later from another camera: sun, surface texture and tints
        kept (a multi-view capture sees one static, consistently lit scene, which SfM relies
        on), exposure, white balance, blur and sensor noise drawn anew per image."""
        return dataclasses.replace(self, exposure=float(rng.uniform(0.85, 1.1)),
                                   colour_cast=tuple(rng.uniform(0.97, 1.03, size=3)),
                                   blur_sigma_px=float(rng.uniform(0, 0.8)), noise_sigma=float(rng.uniform(0.003, 0.015)))


def _value_noise(points: np.ndarray, scale: float, seed: int) -> np.ndarray:
    """Seeded smooth 3D noise in about [-1, 1]: octaves of many random plane waves (enough
    of them that no stripe pattern shows)."""
    rng = np.random.default_rng(seed)
    total = np.zeros(len(points), np.float32)
    for octave in range(4):
        directions = rng.normal(size=(16, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        frequency = 2 * np.pi / (scale * 2.0**-octave) * rng.uniform(0.8, 1.25, size=16)
        phases = rng.uniform(0, 2 * np.pi, size=16)
        waves = np.sin(points @ (directions * frequency[:, None]).T + phases)
        total += (waves.sum(axis=1) / 4 * 0.5**octave).astype(np.float32)
    return np.clip(total, -1, 1)


def _ground_texture(seed: int, size: int = 512) -> np.ndarray:
    """Tileable 2D texture (size, size) in about [-1, 1]: blurred white noise over octaves
    (gravel, soil patches)."""
    rng = np.random.default_rng(seed)
    texture = np.zeros((size, size), np.float32)
    frequency = np.fft.fftfreq(size)
    radius2 = frequency[:, None] ** 2 + frequency[None, :] ** 2
    for sigma, weight in ((24.0, 0.6), (6.0, 0.3), (1.5, 0.25), (0.6, 0.2)):
        noise = rng.normal(size=(size, size))
        # Gaussian blur as a product in the frequency domain: periodic, so the tile wraps
        blurred = np.fft.ifft2(np.fft.fft2(noise) * np.exp(-2 * (np.pi * sigma) ** 2 * radius2)).real
        texture += (weight * blurred / (blurred.std() + 1e-6)).astype(np.float32)
    return np.clip(texture / 2.0, -1, 1)


def _sample_ground(texture: np.ndarray, xy: np.ndarray, period_m: float = 4.0) -> np.ndarray:
    size = texture.shape[0]
    uv = (xy / period_m % 1.0) * size
    i, j = uv[:, 1].astype(np.int64) % size, uv[:, 0].astype(np.int64) % size
    return texture[i, j]


def unoccluded_pixels(scene: o3d.t.geometry.RaycastingScene, labels: np.ndarray, rays: np.ndarray) -> np.ndarray:
    """Pixels each label would cover with nothing in front of it (its amodal area within the
    image): per label, the rays that meet it anywhere along their length, not only first.
    Indexed by label, length max label + 1."""
    crossings = {k: v.numpy() for k, v in scene.list_intersections(o3d.core.Tensor(rays)).items()}
    hit_labels = labels[crossings["geometry_ids"].astype(np.int64)].astype(np.int64)
    span = int(labels.max(initial=0)) + 1
    # a ray crosses a closed rock twice (in and out): count each (ray, label) pair once
    pairs = np.unique(crossings["ray_ids"].astype(np.int64) * span + hit_labels)
    return np.bincount(pairs % span, minlength=span)


def render(geometry: SceneGeometry, camera: Camera, style: RenderStyle = RenderStyle(),
           rng: np.random.Generator | None = None, *, unoccluded: bool = False) -> dict[str, np.ndarray]:
    """RGB (H, W, 3) uint8, instance mask (H, W) int32 (0 ground, -1 sky), depth (H, W)
    float32 m along the optical axis (0 where nothing is hit); with `unoccluded`, also
    "unoccluded_px": each label's pixel count with nothing in front of it
    (`unoccluded_pixels`), so a mask's area over it is the share of the rock in view.
    It draws nothing from `rng`: the photo is the same with it or without."""
    rng = rng or np.random.default_rng(style.seed)
    scene, labels, albedos = geometry.build()
    rays = camera.rays().reshape(-1, 6)
    hits = scene.cast_rays(o3d.core.Tensor(rays))
    t = hits["t_hit"].numpy()
    ids = hits["geometry_ids"].numpy()
    valid = np.isfinite(t)
    safe_ids = np.where(valid, ids, 0).astype(np.int64)
    points = rays[:, :3] + rays[:, 3:] * np.where(valid, t, 0)[:, None]
    normals = hits["primitive_normals"].numpy()
    facing = np.einsum("ij,ij->i", normals, rays[:, 3:]) > 0
    normals[facing] *= -1                                   # normals towards the camera
    sun = -np.asarray(style.sun_direction, np.float32)
    sun /= np.linalg.norm(sun)
    lambert = np.clip(normals @ sun, 0, None)
    # cast shadows: is the sun visible from the hit point?
    shadow_rays = np.concatenate([points + normals * 1e-3, np.broadcast_to(sun, points.shape)], axis=1)
    occluded = scene.test_occlusions(o3d.core.Tensor(shadow_rays.astype(np.float32))).numpy()
    lit = lambert * (~occluded) * style.sun_intensity
    albedo = albedos[safe_ids].copy()
    label = np.where(valid, labels[safe_ids], -1)
    rock = label > 0
    ground = label == 0
    texture = _value_noise(points[rock], style.texture_scale_m, style.seed)
    # per-instance tint: each rock its own brightness, a slight hue shift
    tint_rng = np.random.default_rng(style.seed + 1)
    count = max(int(labels.max(initial=0)), 0) + 2
    tint = tint_rng.uniform(0.8, 1.1, size=(count, 1)) * tint_rng.uniform(0.97, 1.03, size=(count, 3))
    albedo[rock] *= tint[label[rock]] * (1 + style.texture_contrast * texture[:, None])
    ground_texture = _sample_ground(_ground_texture(style.seed), points[ground, :2])
    albedo[ground] *= (1 + geometry.ground_texture * ground_texture[:, None])
    radiance = albedo * (lit + style.ambient)[:, None]
    sky = np.array([0.55, 0.66, 0.85], np.float32)
    radiance[~valid] = sky
    image = radiance.reshape(camera.height, camera.width, 3) * style.exposure * np.asarray(style.colour_cast, np.float32)
    if style.blur_sigma_px > 0.05:
        image = cv2.GaussianBlur(image, (0, 0), style.blur_sigma_px)
    image = image + rng.normal(0, style.noise_sigma, size=image.shape).astype(np.float32)
    srgb = np.where(image <= 0.0031308, 12.92 * image, 1.055 * np.clip(image, 0, None) ** (1 / 2.4) - 0.055)
    rgb = np.clip(srgb * 255 + 0.5, 0, 255).astype(np.uint8)
    depth = np.where(valid, t * (rays[:, 3:] @ camera.rotation[:, 2]), 0).astype(np.float32)
    output = {"rgb": rgb, "instance": label.reshape(camera.height, camera.width).astype(np.int32),
              "depth": depth.reshape(camera.height, camera.width)}
    if unoccluded:
        output["unoccluded_px"] = unoccluded_pixels(scene, labels, rays)
    return output
