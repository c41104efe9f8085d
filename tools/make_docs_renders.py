"""Example renders of the synthetic world for the docs (docs/world_*.png).

    .venv/bin/python tools/make_docs_renders.py [--out docs] [--seed 0]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
from agg_capture.core.conveyor import ConveyorRig, image_rock
from agg_capture.core.datasets import make_pile, pile_cameras, render_pile_views
from agg_capture.core.pairs import PairConfig, shape_pairs
from agg_capture.core.particles import generate_library
from agg_capture.core.sensors import (
    LIDAR_FACES,
    Camera,
    LidarRig,
    RenderStyle,
    SceneGeometry,
    geometry_from_pile,
    render,
    scan_lidars,
)


def _colour_ids(ids: np.ndarray) -> np.ndarray:
    rng = np.random.default_rng(0)
    palette = rng.integers(40, 255, size=(int(ids.max(initial=0)) + 2, 3)).astype(np.uint8)
    out = palette[np.clip(ids, 0, None)]
    out[ids <= 0] = 0
    return out


def _save(path: Path, rgb: np.ndarray) -> None:
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    print(f"wrote {path}")


def _points_image(points: np.ndarray, colours: np.ndarray, camera: Camera) -> np.ndarray:
    image = np.full((camera.height, camera.width, 3), 255, np.uint8)
    local = (points - camera.position) @ camera.rotation
    front = local[:, 2] > 0.01
    pixels = (local[front] / local[front, 2:3]) @ camera.k.T
    order = np.argsort(-local[front, 2])                     # far first, near drawn last
    for (u, v, _), colour in zip(pixels[order].astype(int), colours[front][order]):
        if 0 <= u < camera.width and 0 <= v < camera.height:
            cv2.circle(image, (int(u), int(v)), 1, tuple(int(c) for c in colour), -1)
    return image


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs"))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)

    # library: eight rocks, each rendered alone
    tiles = []
    for particle in generate_library({"RR3": 4, "RR4": 4}, seed=args.seed):
        scale = float(np.ptp(particle.vertices, axis=0).max())
        geometry = SceneGeometry(meshes=[(particle.vertices - [0, 0, particle.vertices[:, 2].min()], particle.faces, 1,
                                          np.array([0.74, 0.69, 0.58]))])
        camera = Camera.from_fov(240, 200, 30.0, eye=np.array([1.4, -1.8, 1.3]) * scale * 1.3, target=(0, 0, scale * 0.3))
        tiles.append(render(geometry, camera, RenderStyle(noise_sigma=0.004))["rgb"])
    _save(out / "world_library.png", np.vstack([np.hstack(tiles[:4]), np.hstack(tiles[4:])]))

    # a dumped RR3+RR4 pile: ring photo, its instance mask, a UAV view
    scene = make_pile(args.seed, mix="RR3+RR4", pool_size=12, rocks=150)
    ring = pile_cameras("ring", rng, width=480, height=360)[0]
    uav = pile_cameras("uav", rng, width=480, height=360)[8]
    photo, uav_view = render_pile_views(scene, [ring, uav], rng)
    _save(out / "world_pile.png", np.hstack([photo["rgb"], _colour_ids(photo["instance"]), uav_view["rgb"]]))

    # the 15-LiDAR scan of the same pile, seen from a ring camera, coloured by instance
    scan = scan_lidars(geometry_from_pile(scene, faces=LIDAR_FACES), LidarRig(), rng, range_noise_m=0.002)
    on_rocks = scan["instance_id"] > 0
    view = Camera.from_fov(480, 360, 50.0, eye=(2.2, -2.2, 1.6), target=(0, 0, 0.1))
    cloud = _points_image(scan["xyz"][on_rocks], _colour_ids(scan["instance_id"][on_rocks]), view)
    rgb_cloud = _points_image(scan["xyz"][on_rocks], scan["rgb"][on_rocks], view)
    _save(out / "world_lidar.png", np.hstack([rgb_cloud, cloud]))

    # conveyor triplet
    rock = generate_library({"RR3": 1}, seed=args.seed + 1)[0]
    session = image_rock(rock, ConveyorRig(width=400, height=300), rng, orientations=1)
    _save(out / "world_conveyor.png", np.vstack([np.hstack(session.calibration.rgb), np.hstack(session.triplets[0].rgb)]))

    # a partial-complete pair at visibility 3, 6 and complete
    pairs = shape_pairs(rock, PairConfig(orientations=1), rng)
    eye = np.array([0.0, -1.0, 0.4]) * rock.morphology.equivalent_spherical_diameter_m * 4
    camera = Camera.from_fov(300, 300, 40.0, eye=eye, target=(0, 0, 0))
    panels = []
    for points in (pairs[0].partial, pairs[3].partial, pairs[0].complete[::4]):
        shade = np.clip(((points[:, 2] - points[:, 2].min()) / np.ptp(points[:, 2]) * 180 + 50), 0, 255).astype(np.uint8)
        panels.append(_points_image(points, np.stack([shade, shade // 2 + 60, 255 - shade], axis=1), camera))
    _save(out / "world_pair.png", np.hstack(panels))


if __name__ == "__main__":
    main()
