"""Datasets on disk, deterministic from a seed (one function per dataset; `agg sim ...`).

    library/   <id>.ply (LOD0), <id>_lod<faces>.ply, library.json (morphology, mass)
    piles/     scene_<k>.npz (xyz, rgb, lidar_id, instance_id), scene_<k>.json (per-instance truth; its
               stored_truth block names truth/scene_<k>.ply.gz: every rock in its final pose and the ground)
    images/    images/<name>.png, instances/<name>.png (uint16 ids), annotations.json (COCO, RLE masks,
               each with the share of its rock in view: visible_fraction)
    conveyor/  <rock>_o<k>_<view>.png, <rock>_o<k>_<view>_mask.png, conveyor.json (volume, mass, cameras)
    pairs/     <rock>_o<k>_v<n>.npz (partial, complete), split.json
    orbits/    orbit_<k>/images/<camera>.png, truth.json (its stored_truth block names
               truth/surface.ply.gz: every rock in its final pose, agg_core.truth), visible_surface.npy
    turntable/ rock_<id>/side<k>/{images,masks}/<camera>.png, truth.json (morphology, mass, poses,
               cameras), truth/rock.ply.gz
Every folder also gets dataset.json: the command's seed and configuration, and the numeric
platform that computed it (agg_core.numeric_platform: the same seed gives the same bytes
only with the same numpy SIMD loops, which `agg sim` caps at AVX2 on every machine).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import open3d as o3d
from agg_core.jsonio import dump_json
from agg_core.numeric_platform import numeric_platform
from agg_core.rig import STOCKPILE_BALL_DIAMETER_M
from agg_core.truth import write_stored_surfaces
from pycocotools import mask as coco_mask

from agg_capture.core.conveyor import VIEW_AXES, ConveyorRig, image_rock
from agg_capture.core.pairs import PairConfig, shape_pairs, split_by_shape
from agg_capture.core.particles import Particle, generate_library, library_summary
from agg_capture.core.references import BALL_LABEL, calibration_ball, marker_blocks
from agg_capture.core.sensors import (
    LIDAR_FACES,
    RENDER_FACES,
    ROCK_PALETTES,
    Camera,
    LidarRig,
    RenderStyle,
    SceneGeometry,
    camera_ring,
    geometry_from_pile,
    handheld_path,
    render,
    scan_lidars,
    uav_orbit,
)
from agg_capture.core.stockpile import PileConfig, PileScene, assemble_pile

__all__ = ["OrbitCapture", "TurntableCapture", "make_pile", "orbit_capture", "turntable_capture", "write_conveyor",
           "write_images", "write_library", "write_orbits", "write_pairs", "write_piles"]

Progress = Callable[[int], None]


def _noop(_: int) -> None:
    pass


def _write_manifest(out: Path, manifest: dict) -> None:
    dump_json(out / "dataset.json", {**manifest, "platform": numeric_platform()})


def _categories(mix: str) -> list[str]:
    return [c.strip() for c in mix.split("+") if c.strip()]


def make_pile(seed: int, *, mix: str = "RR3", form: str = "cone", pool_size: int = 20, rocks: int = 150,
              pool: list[Particle] | None = None, release: str = "legacy", max_sim_s: float = 8.0) -> PileScene:
    """One settled pile of about `rocks` rocks; the instance pool is made from (seed,
    category) so scenes of one seed reuse the same rocks. `release` and `max_sim_s`: PileConfig's
    (how a cone's waves are released; the settling time after the last)."""
    if pool is None:
        counts = {category: pool_size for category in _categories(mix)}
        pool = generate_library(counts, seed=seed)
    rng = np.random.default_rng([seed, 1])
    largest = max(float(np.ptp(p.vertices, axis=0).max()) for p in pool) * 1.05
    fraction = 0.22 if form == "cone" else 0.8
    if form == "cone" and 2.0 * fraction // largest < 2:
        fraction = 0.6   # large rocks: widen the release grid rather than drop one at a time
    grid_n = max(1, min(3 if form == "cone" else 8, int(2.0 * fraction // largest)))
    return assemble_pile(pool, PileConfig(form=form, layers=(max(1, -(-rocks // (grid_n * grid_n))),) * 2,
                                          grid_n=grid_n, grid_fraction=fraction, max_instances=rocks,
                                          release=release, max_sim_s=max_sim_s), rng)


def pile_truth(scene: PileScene) -> list[dict]:
    truth = []
    for instance in scene.instances:
        particle = scene.pool[instance.particle_index]
        truth.append({"instance_id": instance.instance_id, "particle_id": particle.particle_id,
                      "category": particle.category, "rotation": instance.rotation, "translation_m": instance.translation,
                      "mass_kg": particle.mass_kg, "morphology": particle.morphology.as_dict()})
    return truth


def joined_surface(meshes, roi_m: float) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int, int]]]:
    """(vertices, faces) of `meshes` ((vertices, faces, instance id or None), rocks first) and
    the ground (z = 0, 1.5 x the region of interest) as one mesh, and each rock's faces in it
    (instance id, first face, face count): what agg_core.truth stores."""
    half = 1.5 * roi_m
    meshes = [*meshes, (np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]], float),
                        np.array([[0, 1, 2], [0, 2, 3]]), None)]
    vertices, faces, rocks, offset, first_face = [], [], [], 0, 0
    for v, f, instance_id in meshes:
        vertices.append(np.asarray(v, float))
        faces.append(np.asarray(f, np.int64) + offset)
        if instance_id is not None:
            rocks.append((int(instance_id), first_face, len(f)))
        offset += len(v)
        first_face += len(f)
    return np.concatenate(vertices), np.concatenate(faces), rocks


def pile_surface(scene: PileScene) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int, int]]]:
    """The pile's stored true surface: every rock in its final pose at the detail the LiDARs
    scanned, and the ground."""
    rocks = [(v, f, i) for v, f, i, _ in geometry_from_pile(scene, faces=LIDAR_FACES).meshes]
    return joined_surface(rocks, scene.config.roi_m)


def write_library(out: Path, counts: dict[str, int], seed: int, progress: Progress = _noop) -> list[dict]:
    out.mkdir(parents=True, exist_ok=True)
    entries, particles = [], []
    for name, count in counts.items():
        for particle in generate_library({name: count}, seed=seed):
            particles.append(particle)
            mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(particle.vertices),
                                             o3d.utility.Vector3iVector(particle.faces))
            o3d.io.write_triangle_mesh(str(out / f"{particle.particle_id}.ply"), mesh)
            for faces, (vertices, triangles) in particle.lods.items():
                lod = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(triangles))
                o3d.io.write_triangle_mesh(str(out / f"{particle.particle_id}_lod{faces}.ply"), lod)
            entries.append({"particle_id": particle.particle_id, "category": particle.category, "mass_kg": particle.mass_kg,
                            "specific_gravity": particle.specific_gravity, "morphology": particle.morphology.as_dict(),
                            "lods": sorted(particle.lods)})
            progress(1)
    summary = library_summary(particles)
    dump_json(out / "library.json", {"particles": entries, "summary": summary})
    _write_manifest(out, {"kind": "library", "seed": seed, "counts": counts})
    return summary


def write_piles(out: Path, count: int, seed: int, *, mix: str = "RR3", form: str = "cone", rocks: int = 150,
                release: str = "legacy", max_sim_s: float = 8.0, progress: Progress = _noop) -> None:
    PileConfig(form=form, release=release, max_sim_s=max_sim_s).validate()    # before any pile is made
    out.mkdir(parents=True, exist_ok=True)
    pool = generate_library({c: 20 for c in _categories(mix)}, seed=seed)
    for index in range(count):
        scene = make_pile(seed * 1000 + index, pool=pool, form=form, rocks=rocks, release=release, max_sim_s=max_sim_s)
        scan = scan_lidars(geometry_from_pile(scene, faces=LIDAR_FACES, rng=np.random.default_rng(index)), LidarRig(),
                           np.random.default_rng([seed, index]), range_noise_m=0.002)
        np.savez_compressed(out / f"scene_{index:04d}.npz", **{k: v for k, v in scan.items() if k != "rays_cast"})
        visible = np.bincount(scan["instance_id"][scan["instance_id"] > 0], minlength=len(scene.instances) + 1)
        truth = pile_truth(scene)
        for entry in truth:
            entry["visible_points"] = int(visible[entry["instance_id"]])
        document = {"stats": scene.reproducible_stats(), "instances": truth, "roi_m": scene.config.roi_m}
        dump_json(out / f"scene_{index:04d}.json",
                  write_stored_surfaces(out, document, *pile_surface(scene), surface=f"truth/scene_{index:04d}.ply.gz"))
        progress(1)
    _write_manifest(out, {"kind": "piles", "seed": seed, "count": count, "mix": mix, "form": form, "rocks": rocks,
                          "release": release, "max_sim_s": max_sim_s, "lidar_rig": LidarRig().__dict__,
                          # each scan's lidar_id indexes these (map frame, m): where each scanner's rays start
                          "lidar_positions_m": LidarRig().positions().round(9).tolist()})


def _coco_category(label: int) -> int:
    return 1 if label < BALL_LABEL else 2 if label == BALL_LABEL else 3


def _coco_annotations(mask: np.ndarray, image_id: int, first_id: int, min_pixels: int = 30,
                      unoccluded_px: np.ndarray | None = None) -> list[dict]:
    """COCO annotations (RLE masks) of every label of at least `min_pixels`; with
    `unoccluded_px` (per label, `render(..., unoccluded=True)`) each also carries
    "visible_fraction": its area over the pixels it would cover unoccluded, within the
    image (a rock cut by the border is not counted as hidden)."""
    annotations = []
    for label in np.unique(mask):
        if label <= 0:
            continue
        binary = np.asfortranarray((mask == label).astype(np.uint8))
        area = int(binary.sum())
        if area < min_pixels:
            continue
        rle = coco_mask.encode(binary)
        rle["counts"] = rle["counts"].decode("ascii")
        annotations.append({"id": first_id + len(annotations), "image_id": image_id,
                            "category_id": _coco_category(int(label)), "instance_id": int(label),
                            "segmentation": rle, "area": area, "bbox": [float(v) for v in coco_mask.toBbox(rle)],
                            "iscrowd": 0})
        if unoccluded_px is not None:
            annotations[-1]["visible_fraction"] = round(min(1.0, area / max(int(unoccluded_px[label]), 1)), 4)
    return annotations


def pile_cameras(kind: str, rng: np.random.Generator, *, width: int = 1024, height: int = 768) -> list[Camera]:
    if kind == "ring":
        return camera_ring(8, 1.0, 3 * np.sqrt(2) * 0.6, width=width, height=height, fov_deg=55)
    if kind == "uav":
        return uav_orbit((2.5, 4.0), 3.5, 6, width=width, height=height, fov_deg=60)
    if kind == "handheld":
        return handheld_path(8, 2.4, rng, width=width, height=height)
    raise ValueError(f"unknown camera path {kind!r} (ring, uav, handheld)")


def pile_markers(scene: PileScene):
    """Red, blue and yellow marker blocks at a corner of the ROI, legs of 0.8 x the ROI edge."""
    half = scene.config.roi_m / 2
    return marker_blocks((-1.05 * half, -1.05 * half, 0.0), spacing_m=0.8 * scene.config.roi_m)


def render_pile_views(scene: PileScene, cameras: list[Camera], rng: np.random.Generator,
                      palette: str = "dolomite", *, ball_in_view: bool = False,
                      consistent_light: bool = False, unoccluded: bool = False) -> list[dict]:
    """One render per camera. The three marker blocks (3D scale reference) stand around the
    pile at known distances; the blue 2.25 in. calibration ball lies at the pile's foot
    (a static scene, for multi-view work) or, with `ball_in_view`, on the pile face each
    photo looks at, as a photographer places it for single 2D photos (seed ch. 5).
    `consistent_light`: one capture of a static scene (an orbit for SfM): sun, texture and
    rock tints shared by all views, only exposure and sensor effects vary; otherwise each
    view is its own randomised photo (2D training data). `unoccluded`: each render also
    counts every label's unoccluded pixels (`render`), for the truth's visible fractions."""
    geometry = geometry_from_pile(scene, faces=RENDER_FACES, palette=palette, rng=rng)
    geometry.meshes.extend(pile_markers(scene).meshes)
    foot = (1.1 * scene.config.roi_m / 2, 0.15 * scene.config.roi_m, 0.0286)
    outputs = []
    scene_style = RenderStyle.random(rng) if consistent_light else None
    for camera in cameras:
        centre = _ball_spot(geometry, camera, rng) if ball_in_view else None
        ball = calibration_ball(foot if centre is None else centre)
        view = dataclasses.replace(geometry, meshes=[*geometry.meshes, *ball.meshes])
        style = scene_style.next_exposure(rng) if scene_style is not None else RenderStyle.random(rng)
        outputs.append(render(view, camera, style, rng, unoccluded=unoccluded))
    return outputs


def _ball_spot(geometry, camera: Camera, rng: np.random.Generator, radius_m: float = 0.0286):
    """Where a ray through the lower middle of the photo meets the pile (or ground): the ball
    rests there, on the surface facing the camera. None when the ray meets nothing."""
    raycaster, _, _ = geometry.build()
    u = rng.uniform(0.3, 0.7) * camera.width
    v = rng.uniform(0.5, 0.75) * camera.height
    ray = camera.rays()[int(v), int(u)][None]                 # origin, unit direction
    hit = raycaster.cast_rays(o3d.core.Tensor(ray))
    t = float(hit["t_hit"].numpy()[0])
    if not np.isfinite(t):
        return None
    normal = hit["primitive_normals"].numpy()[0]
    if normal @ ray[0, 3:] > 0:
        normal = -normal
    return ray[0, :3] + ray[0, 3:] * t + normal * radius_m * 1.05


def write_images(out: Path, scenes: int, seed: int, *, paths: tuple[str, ...] = ("ring", "uav", "handheld"),
                 width: int = 1024, height: int = 768, rocks: int = 150, progress: Progress = _noop) -> None:
    (out / "images").mkdir(parents=True, exist_ok=True)
    (out / "instances").mkdir(parents=True, exist_ok=True)
    pool = generate_library({"RR3": 20, "RR4": 10}, seed=seed)
    coco = {"images": [], "annotations": [], "categories": [{"id": 1, "name": "rock"},
                                                             {"id": 2, "name": "calibration_ball"},
                                                             {"id": 3, "name": "marker_block"}]}
    for index in range(scenes):
        scene = make_pile(seed * 1000 + index, pool=pool, form="cone" if index % 2 == 0 else "layered", rocks=rocks)
        rng = np.random.default_rng([seed, index, 7])
        palette = "dolomite" if index % 2 == 0 else "limestone"
        for path in paths:
            cameras = pile_cameras(path, rng, width=width, height=height)
            for camera, output in zip(cameras, render_pile_views(scene, cameras, rng, palette, unoccluded=True)):
                name = f"s{index:03d}_{camera.name}"
                cv2.imwrite(str(out / "images" / f"{name}.png"), cv2.cvtColor(output["rgb"], cv2.COLOR_RGB2BGR))
                cv2.imwrite(str(out / "instances" / f"{name}.png"), np.clip(output["instance"], 0, 65535).astype(np.uint16))
                image_id = len(coco["images"]) + 1
                coco["images"].append({"id": image_id, "file_name": f"images/{name}.png", "width": width,
                                       "height": height, "scene": index, "camera": camera.name,
                                       "k": camera.k, "world_to_camera": camera.world_to_camera})
                coco["annotations"].extend(_coco_annotations(output["instance"], image_id, len(coco["annotations"]) + 1,
                                                             unoccluded_px=output["unoccluded_px"]))
        progress(1)
    dump_json(out / "annotations.json", coco)
    _write_manifest(out, {"kind": "images", "seed": seed, "scenes": scenes, "paths": list(paths)})


def write_conveyor(out: Path, rocks: int, seed: int, *, category: str = "RR3", width: int = 1024, height: int = 768,
                   progress: Progress = _noop) -> None:
    """One session per rock (calibration triplet, then three re-orientations): PNG images,
    uint16 truth masks (1 rock, 1000 ball) and conveyor.json with cameras, light and truth."""
    out.mkdir(parents=True, exist_ok=True)
    rig = ConveyorRig(width=width, height=height)
    sessions = []
    for number, particle in enumerate(generate_library({category: rocks}, seed=seed)):
        session = image_rock(particle, rig, np.random.default_rng([seed, number]))
        triplets = []
        for triplet in [session.calibration, *session.triplets]:
            tag = "cal" if triplet.kind == "calibration" else f"o{triplet.orientation_index}"
            views = []
            for camera, rgb, mask in zip(session.cameras, triplet.rgb, triplet.masks):
                stem = f"{session.particle_id}_{tag}_{camera.name}"
                cv2.imwrite(str(out / f"{stem}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
                cv2.imwrite(str(out / f"{stem}_mask.png"), np.clip(mask, 0, 65535).astype(np.uint16))
                views.append({"camera": camera.name, "image": f"{stem}.png", "mask": f"{stem}_mask.png"})
            triplets.append({"kind": triplet.kind, "orientation": triplet.orientation_index, "light": triplet.light,
                             "views": views})
        sessions.append({"particle_id": session.particle_id, "volume_m3": session.volume_m3, "mass_kg": session.mass_kg,
                         "ball_diameter_m": session.ball_diameter_m, "morphology": particle.morphology.as_dict(),
                         "cameras": [{"name": c.name, "k": c.k, "world_to_camera": c.world_to_camera,
                                      "width": c.width, "height": c.height} for c in session.cameras],
                         "triplets": triplets})
        progress(1)
    dump_json(out / "conveyor.json", sessions)
    _write_manifest(out, {"kind": "conveyor", "seed": seed, "rocks": rocks, "category": category,
                          "view_axes": VIEW_AXES, "width": width, "height": height})


def write_pairs(out: Path, shapes: int, seed: int, *, category: str = "RR3", orientations: int = 16,
                progress: Progress = _noop) -> None:
    out.mkdir(parents=True, exist_ok=True)
    config = PairConfig(orientations=orientations)
    library = generate_library({category: shapes}, seed=seed)
    for index, particle in enumerate(library):
        for pair in shape_pairs(particle, config, np.random.default_rng([seed, index])):
            np.savez_compressed(out / f"{pair.particle_id}_o{pair.orientation:02d}_v{pair.visibility:02d}.npz",
                                partial=pair.partial, complete=pair.complete, rotation=pair.rotation,
                                visible_fraction=pair.visible_fraction)
        progress(1)
    split = split_by_shape([p.particle_id for p in library], np.random.default_rng(seed), orientations=orientations)
    dump_json(out / "split.json", split)
    # each library mesh's morphology, the truth `agg eval completion` measures against
    dump_json(out / "shapes_truth.json", {"format_version": 1, "shapes": {
        p.particle_id: {"morphology": p.morphology.as_dict(), "mass_kg": p.mass_kg} for p in library}})
    _write_manifest(out, {"kind": "pairs", "seed": seed, "shapes": shapes, "category": category,
                          "config": config.__dict__})


@dataclasses.dataclass
class OrbitCapture:
    """A camera flying around one static pile (seed ch. 10's UAV / walk-around capture):
    consistently lit renders, the marker blocks, and the truth to evaluate a reconstruction."""

    scene: PileScene
    cameras: list[Camera]
    renders: list[dict]
    markers: object                      # references.ScaleReference of the three blocks

    def surface_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Every true surface (rocks at full detail, marker blocks, a ground square of 3 ROI
        edges) as one triangle mesh (vertices m, faces)."""
        vertices, faces, _ = self.surface_with_rocks()
        return vertices, faces

    def surface_with_rocks(self) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int, int]]]:
        """surface_mesh and each rock's faces in it: (instance id, first face, face count);
        the rocks come first, in the scene's order (what agg_core.truth stores)."""
        rocks = [(v, f, i) for v, f, i, _ in geometry_from_pile(self.scene, faces=RENDER_FACES).meshes]
        markers = [(v, f, None) for v, f, _, _ in self.markers.meshes]
        return joined_surface(rocks + markers, self.scene.config.roi_m)

    def rock_meshes(self) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """(instance id, world vertices, faces) of every rock at the renders' detail."""
        vertices, faces, rocks = self.surface_with_rocks()
        return [(rock, vertices, faces[first:first + count]) for rock, first, count in rocks]

    def visible_surface(self, voxel_m: float = 0.005, min_views: int = 2, stride: int = 2) -> np.ndarray:
        """Centres of the voxels of true surface inside the ROI that at least `min_views`
        cameras see (from the rendered depth): what a reconstruction could complete."""
        cells, owners = [], []
        half = self.scene.config.roi_m / 2
        for index, (camera, output) in enumerate(zip(self.cameras, self.renders)):
            depth = output["depth"][::stride, ::stride]
            v, u = np.nonzero(depth > 0)
            z = depth[v, u]
            pixels = np.stack([(u * stride + 0.5) * z, (v * stride + 0.5) * z, z], axis=1)
            points = (pixels @ np.linalg.inv(camera.k).T) @ camera.rotation.T + camera.position
            points = points[(np.abs(points[:, 0]) <= half) & (np.abs(points[:, 1]) <= half)]
            cell = np.unique(np.floor(points / voxel_m).astype(np.int64), axis=0)
            cells.append(cell)
            owners.append(np.full(len(cell), index))
        cells = np.concatenate(cells)
        unique, counts = np.unique(cells, axis=0, return_counts=True)
        return (unique[counts >= min_views] + 0.5) * voxel_m

    def truth(self) -> dict:
        tops = self.markers.marker_points
        return {"pile": self.scene.reproducible_stats(), "roi_m": self.scene.config.roi_m,
                "instances": pile_truth(self.scene),
                "cameras": [{"name": c.name, "k": c.k, "world_to_camera": c.world_to_camera, "width": c.width,
                             "height": c.height} for c in self.cameras],
                # block order: red, blue, yellow (references.marker_blocks)
                "markers": {"red_m": tops[0], "blue_m": tops[1], "yellow_m": tops[2], "edge_m": self.markers.size_m,
                            "blue_red_m": float(np.linalg.norm(tops[1] - tops[0])),
                            "blue_yellow_m": float(np.linalg.norm(tops[1] - tops[2]))},
                "calibration_ball": {"diameter_m": STOCKPILE_BALL_DIAMETER_M}}


def orbit_capture(seed: int, *, images: int = 24, width: int = 1024, height: int = 768,
                  heights_m: tuple[float, ...] = (1.5, 2.5), radius_m: float = 2.2, fov_deg: float = 60.0,
                  mix: str = "RR3", rocks: int = 100, palette: str = "dolomite", render: bool = True) -> OrbitCapture:
    """`images` photos on orbits at `heights_m` (split evenly), each aimed at the pile centre,
    in flight order (orbit by orbit), one static consistently lit scene. `render=False`:
    the scene, cameras and markers only (the truth of a recorded orbit, regenerated)."""
    scene = make_pile(seed, mix=mix, pool_size=12, rocks=rocks)
    per_orbit = -(-images // len(heights_m))
    cameras = uav_orbit(heights_m, radius_m, per_orbit, width=width, height=height, fov_deg=fov_deg)[:images]
    rng = np.random.default_rng([seed, 11])
    renders = render_pile_views(scene, cameras, rng, palette, consistent_light=True) if render else []
    return OrbitCapture(scene, cameras, renders, pile_markers(scene))


def write_orbits(out: Path, count: int, seed: int, *, images: int = 24, width: int = 1024, height: int = 768,
                 mix: str = "RR3", rocks: int = 100, capture_seeds: list[int] | None = None,
                 progress: Progress = _noop) -> None:
    """orbit_<k>/images/<camera>.png, orbit_<k>/truth.json (cameras, markers, rocks, and the
    stored_truth block naming orbit_<k>/truth/surface.ply.gz: every rock in its final pose,
    the markers and the ground, agg_core.truth), orbit_<k>/visible_surface.npy.

    capture_seeds: orbit_capture seeds to write (orbit_<seed>, the bundled bag's palette;
    seed 0 is the bag's pile) instead of `count` orbits of seed * 1000 + k with alternating
    palettes."""

    jobs = ([(f"orbit_{s:03d}", s, "dolomite") for s in capture_seeds] if capture_seeds is not None else
            [(f"orbit_{k:03d}", seed * 1000 + k, "dolomite" if k % 2 == 0 else "limestone") for k in range(count)])
    for name, capture_seed, palette in jobs:
        folder = out / name
        (folder / "images").mkdir(parents=True, exist_ok=True)
        capture = orbit_capture(capture_seed, images=images, width=width, height=height, mix=mix, rocks=rocks,
                                palette=palette)
        for camera, output in zip(capture.cameras, capture.renders):
            cv2.imwrite(str(folder / "images" / f"{camera.name}.png"), cv2.cvtColor(output["rgb"], cv2.COLOR_RGB2BGR))
        np.save(folder / "visible_surface.npy", capture.visible_surface().astype(np.float32))
        truth = capture.truth()
        truth["capture_seed"], truth["palette"] = capture_seed, palette
        dump_json(folder / "truth.json", write_stored_surfaces(folder, truth, *capture.surface_with_rocks()))
        progress(1)
    _write_manifest(out, {"kind": "orbits", "seed": seed, "count": len(jobs), "images": images,
                          "width": width, "height": height, "mix": mix, "rocks": rocks,
                          "capture_seeds": capture_seeds})


@dataclasses.dataclass
class TurntableCapture:
    """One side of a rock on a turntable photographed all round by a fixed camera (seed ch.
    6), as views on a ring; `pose` (4, 4) places the particle's mesh on the table."""

    particle: Particle
    side: int
    pose: np.ndarray
    cameras: list[Camera]
    renders: list[dict]
    labels: object                       # references.ScaleReference of the four corner labels


def turntable_capture(particle: Particle, side: int, seed: int, *, views: int = 20, width: int = 1024, height: int = 768,
                      radius_m: float = 0.40, height_m: float = 0.28, fov_deg: float = 40.0,
                      label_side_m: float = 0.30) -> TurntableCapture:
    """Side 0: the rock as it lies; side 1: turned over (180 degrees about x) and put back,
    a random turn about z either way. The table is white card (little texture), the four
    corner labels give the scale; instance 1 is the rock."""
    from scipy.spatial.transform import Rotation

    from agg_capture.core.references import turntable_labels

    rng = np.random.default_rng([seed, side, 5])
    flip = Rotation.from_euler("x", 180 * side, degrees=True) * Rotation.from_euler("z", rng.uniform(0, 360), degrees=True)
    vertices = particle.vertices @ flip.as_matrix().T
    offset = -np.array([*np.mean(vertices[:, :2], axis=0), vertices[:, 2].min()])
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = flip.as_matrix(), offset
    labels = turntable_labels(label_side_m)
    geometry = SceneGeometry(meshes=[(vertices + offset, particle.faces, 1, np.array(ROCK_PALETTES["dolomite"][0])),
                                     *labels.meshes], ground_albedo=(0.85, 0.85, 0.82), ground_texture=0.03)
    top = float(np.ptp(vertices[:, 2]))
    cameras = camera_ring(views, height_m, radius_m, width=width, height=height, fov_deg=fov_deg,
                          target=(0.0, 0.0, top / 2), phase=rng.uniform(0, 2 * np.pi))
    # a close-up shows the grain of the stone: more albedo contrast at a finer scale than a
    # pile seen from metres away
    style = dataclasses.replace(RenderStyle.random(rng), texture_contrast=0.5, texture_scale_m=float(rng.uniform(0.005, 0.012)))
    renders = [render(geometry, camera, style.next_exposure(rng), rng) for camera in cameras]
    return TurntableCapture(particle, side, pose, cameras, renders, labels)



def write_turntable(out: Path, rocks: int, seed: int, *, category: str = "RR3", views: int = 20, width: int = 1024,
                    height: int = 768, progress: Progress = _noop) -> None:
    """Both sides of `rocks` library rocks on the turntable (seed ch. 6), with their truth:

        rock_<id>/truth.json         particle id, category, morphology and mass of the rock,
                                     each side's pose and cameras (name, K), the stored mesh
        rock_<id>/truth/rock.ply.gz  the rock's mesh in its library frame (agg_core.truth)
        rock_<id>/side<k>/images/<camera>.png, side<k>/masks/<camera>.png (the render's
                                     true rock mask, 255 on the rock)

    `agg eval particles --dataset` reconstructs, stitches and measures each rock from these
    files alone."""
    from agg_core.truth import TRUTH_FORMAT_VERSION, write_mesh

    from agg_capture.core.particles import generate_library

    for particle in generate_library({category: rocks}, seed=seed):
        folder = out / f"rock_{particle.particle_id}"
        write_mesh(folder / "truth" / "rock.ply.gz", particle.vertices, particle.faces)
        sides = []
        for side in (0, 1):
            capture = turntable_capture(particle, side, seed, views=views, width=width, height=height)
            for sub in ("images", "masks"):
                (folder / f"side{side}" / sub).mkdir(parents=True, exist_ok=True)
            for camera, output in zip(capture.cameras, capture.renders):
                cv2.imwrite(str(folder / f"side{side}" / "images" / f"{camera.name}.png"),
                            cv2.cvtColor(output["rgb"], cv2.COLOR_RGB2BGR))
                cv2.imwrite(str(folder / f"side{side}" / "masks" / f"{camera.name}.png"),
                            (output["instance"] == 1).astype(np.uint8) * 255)
            sides.append({"side": side, "pose": capture.pose.tolist(),
                          "cameras": [{"name": c.name, "k": np.asarray(c.k).tolist()} for c in capture.cameras]})
        dump_json(folder / "truth.json", {
            "particle_id": particle.particle_id, "category": particle.category,
            "morphology": particle.morphology.as_dict(), "mass_kg": particle.mass_kg,
            "specific_gravity": particle.specific_gravity, "sides": sides,
            "stored_truth": {"format_version": TRUTH_FORMAT_VERSION, "mesh": "truth/rock.ply.gz"}})
        progress(1)
    _write_manifest(out, {"kind": "turntable", "seed": seed, "rocks": rocks, "category": category, "views": views,
                          "width": width, "height": height})
