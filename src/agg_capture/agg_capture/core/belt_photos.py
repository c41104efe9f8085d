"""Photos of aggregates on a conveyor belt or on soil, looking down at a densely packed rock
field (`agg sim images --style belt`): the kind of photo a belt camera or a person with a phone
takes of crushed stone, as in the real labelled set (`../shared/data/real-rocks`).

What differs from the pile photos of `datasets.write_images` (a pile seen from around it):
- the frame is full of rocks: a settled layer seen from 0.9-2.4 m (10-60 rocks in view), straight down or tilted
  up to 25 degrees, any roll; some views fall on the bare belt or soil beside the layer;
- backgrounds: belt rubber (dark green, grey or black, streaked along the belt) or soil;
- rock colours beyond grey: ochre, pink, brown, red, grey, or a mix of them in one scene;
- fines and clumps between the rocks: small soil-coloured lumps, not rocks (label 0, as the
  real set labels clumps of fines "glomero", not "roca");
- a belt camera's exposure: strong warm or green casts, over- and under-exposure, vignetting,
  motion blur along the belt, sensor noise and JPEG compression.

Everything is drawn from numpy generators seeded by (seed, scene, view): the same seed gives
the same photos, truth and settings.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import open3d as o3d

from agg_capture.core.particles import generate_library
from agg_capture.core.sensors import RENDER_FACES, Camera, RenderStyle, SceneGeometry, look_at, render

__all__ = ["BELT_PALETTES", "BACKGROUNDS", "belt_cameras", "belt_scene_geometry", "belt_style", "camera_effects",
           "write_belt_images"]

#: rock albedo ranges (linear RGB, light and dark end) of crushed stone seen on belts
BELT_PALETTES = {
    "ochre": ((0.78, 0.60, 0.40), (0.55, 0.38, 0.22)),
    "pink": ((0.85, 0.70, 0.62), (0.62, 0.46, 0.40)),
    "brown": ((0.55, 0.42, 0.32), (0.33, 0.24, 0.17)),
    "red": ((0.70, 0.42, 0.30), (0.48, 0.26, 0.18)),
    "grey": ((0.66, 0.66, 0.64), (0.40, 0.41, 0.42)),
}
#: backgrounds: albedo (linear RGB) and texture contrast
BACKGROUNDS = {
    "belt_green": ((0.035, 0.075, 0.050), 0.35),
    "belt_grey": ((0.070, 0.072, 0.075), 0.30),
    "belt_black": ((0.025, 0.025, 0.027), 0.25),
    "soil": ((0.42, 0.26, 0.12), 0.55),
}
#: fines and clumps: soil colours (linear RGB)
FINES_COLOURS = ((0.55, 0.33, 0.15), (0.40, 0.24, 0.11), (0.62, 0.45, 0.28), (0.30, 0.20, 0.12))


def _lump(rng: np.random.Generator, centre: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A rough, flattened lump (a clump of fines): a jittered icosphere."""
    sphere = o3d.geometry.TriangleMesh.create_sphere(radius=1.0, resolution=4)
    vertices = np.asarray(sphere.vertices) * rng.uniform(0.75, 1.25, size=(len(sphere.vertices), 1))
    vertices *= radius_m * np.array([rng.uniform(0.8, 1.4), rng.uniform(0.8, 1.4), rng.uniform(0.35, 0.7)])
    angle = rng.uniform(0, 2 * np.pi)
    turn = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    return vertices @ turn.T + centre, np.asarray(sphere.triangles)


def belt_scene_geometry(scene, rng: np.random.Generator, *, palette: str, background: str,
                        fines: int) -> SceneGeometry:
    """The settled layer's rocks (each its own albedo between its palette's ends; `mixed`: each
    rock a palette of its own), the background, and `fines` lumps of fines and clumps resting
    on whatever is below them (labelled 0: not rock)."""
    albedo, texture = BACKGROUNDS[background]
    geometry = SceneGeometry(ground_albedo=albedo, ground_texture=texture)
    names = sorted(BELT_PALETTES)
    for index, instance in enumerate(scene.instances):
        vertices, triangles = scene.instance_mesh(index, faces=RENDER_FACES)
        light, dark = (np.asarray(c) for c in BELT_PALETTES[names[rng.integers(len(names))] if palette == "mixed"
                                                             else palette])
        mix = rng.uniform()
        geometry.meshes.append((vertices, triangles, instance.instance_id, light * (1 - mix) + dark * mix))
    raycaster, _, _ = geometry.build()
    half = 0.8 * scene.config.roi_m / 2 * 1.1
    # most on the rock field, some strewn on the bare belt or soil around it (dust, spillage)
    spread = np.where(rng.uniform(size=(fines, 1)) < 0.8, half, 2.3 * half)
    xy = rng.uniform(-1, 1, size=(fines, 2)) * spread
    rays = np.concatenate([xy, np.full((fines, 1), 3.0), np.tile([0.0, 0.0, -1.0], (fines, 1))], axis=1)
    heights = 3.0 - raycaster.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    # mostly fine grains (3-10 mm), some clumps (12-30 mm)
    radii = np.where(rng.uniform(size=fines) < 0.85, rng.uniform(0.003, 0.010, fines), rng.uniform(0.012, 0.030, fines))
    for (x, y), z, radius in zip(xy, heights, radii):
        if not np.isfinite(z):
            continue
        vertices, triangles = _lump(rng, np.array([x, y, max(z, 0.0) - 0.3 * radius]), radius)
        colour = np.asarray(FINES_COLOURS[rng.integers(len(FINES_COLOURS))]) * rng.uniform(0.8, 1.15)
        geometry.meshes.append((vertices, triangles, 0, colour))
    return geometry


def belt_cameras(rng: np.random.Generator, count: int, *, width: int, height: int, field_half_m: float,
                 bare_share: float = 0.1) -> list[Camera]:
    """Views down at the rock field: eye 0.9-2.4 m up, aimed up to 25 degrees off vertical,
    any roll; `bare_share` of them over the bare background beside the field."""
    cameras = []
    for index in range(count):
        bare = rng.uniform() < bare_share
        centre = (rng.uniform(-0.6, 0.6, 2) * field_half_m if not bare
                  else np.array([rng.choice([-1, 1]) * field_half_m * rng.uniform(1.6, 2.2), rng.uniform(-0.5, 0.5)]))
        eye_height = rng.uniform(0.9, 2.4)          # 10-60 RR3/RR4 rocks in the frame, as on a belt photo
        tilt = np.radians(rng.uniform(0, 25))
        heading = rng.uniform(0, 2 * np.pi)
        target = np.array([*centre, 0.05])
        eye = target + eye_height * np.array([np.sin(tilt) * np.cos(heading), np.sin(tilt) * np.sin(heading),
                                              np.cos(tilt)])
        roll = rng.uniform(0, 2 * np.pi)
        up = np.array([np.cos(roll), np.sin(roll), 0.0])
        fov = rng.uniform(42, 60)
        fx = width / 2 / np.tan(np.radians(fov) / 2)
        k = np.array([[fx, 0, width / 2], [0, fx, height / 2], [0, 0, 1.0]])
        cameras.append(Camera(width, height, k, look_at(eye, target, up), eye, f"belt_{index:02d}"))
    return cameras


def belt_style(rng: np.random.Generator) -> RenderStyle:
    """Lighting of one belt photo: the pile photos' randomisation, then a belt camera's casts
    (warm lamps, green or cool tints) and a wider exposure range."""
    style = RenderStyle.random(rng)
    cast = rng.choice(3)
    colour = ((rng.uniform(1.05, 1.3), rng.uniform(0.95, 1.1), rng.uniform(0.55, 0.85)) if cast == 0     # warm lamp
              else (rng.uniform(0.85, 1.0), rng.uniform(1.0, 1.15), rng.uniform(0.75, 0.95)) if cast == 1  # green
              else tuple(rng.uniform(0.9, 1.1, 3)))
    return dataclasses.replace(style, colour_cast=tuple(float(c) for c in colour),
                               exposure=float(rng.uniform(0.6, 1.5)), ambient=float(rng.uniform(0.15, 0.5)),
                               blur_sigma_px=float(rng.uniform(0, 1.0)), noise_sigma=float(rng.uniform(0.004, 0.04)),
                               texture_contrast=float(rng.uniform(0.08, 0.25)),
                               texture_scale_m=float(rng.uniform(0.003, 0.01)))


def camera_effects(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Vignetting, motion blur along a direction (the belt's travel), JPEG compression."""
    height, width = rgb.shape[:2]
    image = rgb.astype(np.float32)
    y, x = np.mgrid[0:height, 0:width]
    radius2 = ((x - width / 2) ** 2 + (y - height / 2) ** 2) / ((width / 2) ** 2 + (height / 2) ** 2)
    image *= (1 - rng.uniform(0, 0.45) * radius2)[..., None]
    if rng.uniform() < 0.4:
        length = int(rng.integers(3, 9))
        kernel = np.zeros((length, length), np.float32)
        kernel[length // 2] = 1.0 / length
        turn = cv2.getRotationMatrix2D((length / 2 - 0.5, length / 2 - 0.5), float(rng.uniform(0, 180)), 1.0)
        kernel = cv2.warpAffine(kernel, turn, (length, length))
        image = cv2.filter2D(image, -1, kernel / max(kernel.sum(), 1e-6))
    image = np.clip(image + 0.5, 0, 255).astype(np.uint8)
    quality = int(rng.integers(55, 96))
    encoded = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])[1]
    return cv2.cvtColor(cv2.imdecode(encoded, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def write_belt_images(out: Path, scenes: int, seed: int, *, views: int = 8, width: int = 320, height: int = 320,
                      rocks: int = 150, progress=lambda n: None) -> None:
    """`scenes` settled rock layers, `views` photos of each, in the `agg sim images` layout
    (images/, uint16 instances/, COCO annotations.json with RLE masks and visible fractions);
    each scene's palette, background and fines count recorded in the image entries."""
    from agg_core.jsonio import dump_json

    from agg_capture.core.datasets import _coco_annotations, _write_manifest, make_pile

    (out / "images").mkdir(parents=True, exist_ok=True)
    (out / "instances").mkdir(parents=True, exist_ok=True)
    pool = generate_library({"RR3": 20, "RR4": 10}, seed=seed)
    coco = {"images": [], "annotations": [], "categories": [{"id": 1, "name": "rock"}]}
    # soil between the rocks is what most real belt photos show: it is drawn as often as the belts together
    palettes, backgrounds = [*sorted(BELT_PALETTES), "mixed", "mixed"], [*sorted(BACKGROUNDS), "soil", "soil"]
    for index in range(scenes):
        rng = np.random.default_rng([seed, index, 11])
        scene = make_pile(seed * 1000 + index, pool=pool, form="layered", rocks=rocks)
        palette, background = palettes[rng.integers(len(palettes))], backgrounds[rng.integers(len(backgrounds))]
        fines = int(rng.integers(1500, 6000))
        geometry = belt_scene_geometry(scene, rng, palette=palette, background=background, fines=fines)
        cameras = belt_cameras(rng, views, width=width, height=height, field_half_m=0.8 * scene.config.roi_m / 2)
        for camera in cameras:
            view_rng = np.random.default_rng([seed, index, 11, len(coco["images"])])
            output = render(geometry, camera, belt_style(view_rng), view_rng, unoccluded=True)
            rgb = camera_effects(output["rgb"], view_rng)
            name = f"s{index:03d}_{camera.name}"
            cv2.imwrite(str(out / "images" / f"{name}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
            cv2.imwrite(str(out / "instances" / f"{name}.png"), np.clip(output["instance"], 0, 65535).astype(np.uint16))
            image_id = len(coco["images"]) + 1
            coco["images"].append({"id": image_id, "file_name": f"images/{name}.png", "width": width, "height": height,
                                   "scene": index, "camera": camera.name, "palette": palette,
                                   "background": background, "fines": fines, "k": camera.k,
                                   "world_to_camera": camera.world_to_camera})
            coco["annotations"].extend(_coco_annotations(output["instance"], image_id, len(coco["annotations"]) + 1,
                                                         unoccluded_px=output["unoccluded_px"]))
        progress(1)
    dump_json(out / "annotations.json", coco)
    _write_manifest(out, {"kind": "images", "style": "belt", "seed": seed, "scenes": scenes, "views": views,
                          "width": width, "height": height, "rocks": rocks})
