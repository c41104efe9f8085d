"""A multi-view reconstruction against a simulated orbit's truth (`agg sim orbits`):
registered images, scale error, distance of the reconstructed points to the true surface
(median, 95th percentile; all points and those over the pile's ROI) and completeness (share
of the true surface seen by at least two cameras that has a reconstructed point nearby).

The reconstruction is taken in the frame the user gets (the marker ground frame) and
mapped into the simulator's world by the true marker positions, so a wrong scale or frame
shows up as surface error too. The scale error comes from the camera centres (Open3D's
similarity fit of the reconstructed centres to the true ones), independent of the markers.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import open3d as o3d
from agg_core.errors import UsageError
from agg_recon3d.core.markers import MarkerConfig, marker_frame_transform
from agg_recon3d.core.reconstruction import Reconstruction
from agg_recon3d.core.sfm import SfmView
from scipy.spatial import cKDTree

from agg_eval.volume import volume_against_truth

__all__ = ["centre_fit_scale", "evaluate_metric_cloud", "evaluate_reconstruction", "ideal_depth_cloud",
           "ideal_volume_error", "label_points_by_rock", "load_orbit", "marker_config_from_truth", "marker_to_world"]

# a reconstructed point belongs to the nearest true rock within this distance (about the
# reconstruction's 95th-percentile surface error), else to the ground
ROCK_LABEL_DISTANCE_M = 0.015


def load_orbit(folder: Path, jpeg_quality: int | None = None) -> tuple[list[SfmView], dict]:
    """Views (flight order) and truth of one `agg sim orbits` folder. jpeg_quality: each
    photo JPEG-compressed and decoded first, as a UAV camera and the bundled bag deliver
    them (None: the lossless PNG as stored)."""
    folder = Path(folder)
    truth = json.loads((folder / "truth.json").read_text())
    views = []
    for index, camera in enumerate(truth["cameras"]):
        path = folder / "images" / f"{camera['name']}.png"
        bgr = cv2.imread(str(path))
        if bgr is None:
            raise UsageError(f"{path}: missing or unreadable")
        if jpeg_quality is not None:
            _, jpeg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
            bgr = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)
        views.append(SfmView(camera["name"], cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), np.asarray(camera["k"], float),
                             stamp_ns=index))
    return views, truth


def label_points_by_rock(xyz: np.ndarray, truth: dict, rocks: list[tuple[int, np.ndarray, np.ndarray]]) -> np.ndarray:
    """A true rock id per reconstructed point (marker ground frame): the nearest of the true
    `rocks` ((instance id, world vertices, faces) each, agg_core.truth.StoredSurfaces.
    rock_meshes) when it is within ROCK_LABEL_DISTANCE_M and nearer than the ground, else 0.
    The per-point truth a reconstruction lacks, for matching its instances to the rocks."""
    world = marker_to_world(np.asarray(xyz, float), truth)
    raycaster = o3d.t.geometry.RaycastingScene()
    ids = []
    for instance_id, vertices, faces in rocks:
        raycaster.add_triangles(np.asarray(vertices, np.float32), np.asarray(faces, np.uint32))
        ids.append(instance_id)
    closest = raycaster.compute_closest_points(o3d.core.Tensor(world.astype(np.float32)))
    distance = np.linalg.norm(closest["points"].numpy() - world, axis=1)
    labels = np.asarray(ids, np.int64)[closest["geometry_ids"].numpy().astype(np.int64)]
    return np.where((distance < ROCK_LABEL_DISTANCE_M) & (distance < np.abs(world[:, 2])), labels, 0)


def marker_config_from_truth(truth: dict, base: MarkerConfig = MarkerConfig()) -> MarkerConfig:
    """The tape measurements a field crew would enter: the true marker distances."""
    from dataclasses import replace

    markers = truth["markers"]
    return replace(base, blue_red_m=markers["blue_red_m"], blue_yellow_m=markers["blue_yellow_m"],
                   marker_height_m=markers["edge_m"])


def _true_centres(truth: dict) -> dict[str, np.ndarray]:
    centres = {}
    for camera in truth["cameras"]:
        matrix = np.asarray(camera["world_to_camera"], float)
        centres[camera["name"]] = -matrix[:3, :3].T @ matrix[:3, 3]
    return centres


def marker_to_world(xyz: np.ndarray, truth: dict) -> np.ndarray:
    """Points in the marker ground frame mapped into the simulator's world by the true
    marker positions (the frame the user gets, placed where the truth is)."""
    markers = truth["markers"]
    cameras = np.array(list(_true_centres(truth).values()))
    to_world = np.linalg.inv(marker_frame_transform(markers["blue_m"], markers["red_m"], markers["yellow_m"], cameras,
                                                    1.0, markers["edge_m"]))
    return np.asarray(xyz, float) @ to_world[:3, :3].T + to_world[:3, 3]


def centre_fit_scale(centres: dict[str, np.ndarray], truth: dict) -> float:
    """Scale of the similarity that maps the given camera centres onto the true ones (Open3D
    point-to-point estimation with scaling): 1 for a perfectly metric reconstruction."""
    names = [n for n in centres if n in _true_centres(truth)]
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.array([centres[n] for n in names])))
    true = _true_centres(truth)
    target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.array([true[n] for n in names])))
    pairs = o3d.utility.Vector2iVector(np.stack([np.arange(len(names))] * 2, axis=1))
    transform = o3d.pipelines.registration.TransformationEstimationPointToPoint(True).compute_transformation(
        source, target, pairs)
    return float(np.cbrt(np.linalg.det(transform[:3, :3])))


def evaluate_metric_cloud(xyz: np.ndarray, centres: dict[str, np.ndarray], truth: dict,
                          surface: tuple[np.ndarray, np.ndarray], visible: np.ndarray | None = None, *,
                          completeness_m: tuple[float, ...] = (0.005, 0.01), in_world: bool = False,
                          cell_height: str = "mean", base: str = "polygon") -> dict:
    """A cloud and its registered camera centres (by camera name), both in the marker ground
    frame (or, `in_world`, in the simulator's world: a reconstruction aligned to the camera
    poses on /tf, frame "poses"), against the truth: scale error (camera centres), surface
    error, completeness."""
    result = {"points": int(len(xyz))}
    if len(centres) >= 3:
        result["scale_error_pct"] = 100.0 * (1.0 / centre_fit_scale(centres, truth) - 1)
    if len(xyz) == 0:
        return result
    xyz = np.asarray(xyz, float) if in_world else marker_to_world(np.asarray(xyz, float), truth)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(np.asarray(surface[0], np.float32), np.asarray(surface[1], np.uint32))
    distance = scene.compute_distance(o3d.core.Tensor(xyz.astype(np.float32))).numpy()
    half = truth["roi_m"] / 2
    over_pile = (np.abs(xyz[:, 0]) <= half) & (np.abs(xyz[:, 1]) <= half)
    result.update(surface_error_median_mm=1000 * float(np.median(distance)),
                  surface_error_p95_mm=1000 * float(np.percentile(distance, 95)),
                  pile_points=int(over_pile.sum()))
    if over_pile.any():
        result.update(pile_error_median_mm=1000 * float(np.median(distance[over_pile])),
                      pile_error_p95_mm=1000 * float(np.percentile(distance[over_pile], 95)))
    try:
        # the bulk volume a surveyor would take from this cloud (agg volume, base through the
        # square's edge or the ground plane), against the true surface's
        measured, true, error = volume_against_truth(xyz, *surface, truth["roi_m"], cell_height=cell_height,
                                                     base=base)
        result.update(volume_m3=measured.volume_m3, true_volume_m3=true, volume_error_pct=error)
    except ValueError:
        pass                                              # too few points in the square: no volume
    if visible is not None and len(visible):
        nearest, _ = cKDTree(xyz).query(visible, distance_upper_bound=max(completeness_m))
        for tolerance in completeness_m:
            result[f"completeness_{tolerance * 1000:g}mm_pct"] = 100.0 * float(np.mean(nearest <= tolerance))
    return result


def evaluate_reconstruction(reconstruction: Reconstruction, truth: dict, surface: tuple[np.ndarray, np.ndarray],
                            visible: np.ndarray | None = None, *, cell_height: str = "mean",
                            base: str = "polygon") -> dict:
    sfm = reconstruction.sfm
    result = {"images": sfm.images, "registered": len(sfm.registered),
              "registered_pct": 100.0 * len(sfm.registered) / max(sfm.images, 1),
              "reprojection_error_px": sfm.reprojection_error_px, "ok": reconstruction.ok,
              "message": reconstruction.message, "frame": reconstruction.frame, "points": int(len(reconstruction.xyz))}
    if np.isfinite(reconstruction.scale_residual):
        result["scale_residual_pct"] = 100.0 * reconstruction.scale_residual
    if not reconstruction.ok or reconstruction.frame != "markers":
        return result
    centres = {name: pose[:3, 3] for name, pose in reconstruction.cameras.items()}
    result.update(evaluate_metric_cloud(reconstruction.xyz, centres, truth, surface, visible, cell_height=cell_height,
                                        base=base))
    return result


def ideal_depth_cloud(truth: dict, surface: tuple[np.ndarray, np.ndarray], pixel_step: int = 4) -> np.ndarray:
    """(N, 3) world points of perfect depth maps: every `pixel_step`-th pixel of every true
    camera of the orbit cast onto the true rocks and the ground (z = 0). What a flawless
    multi-view stereo would give from this flight: the points sample each surface as densely
    as the cameras see it (steep flanks too), so a volume measure's own bias on the capture
    shows apart from the reconstruction's."""
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(np.asarray(surface[0], np.float32), np.asarray(surface[1], np.uint32))
    reach = 10.0 * max(truth["roi_m"], 1.0)
    ground = np.array([[-reach, -reach, 0], [reach, -reach, 0], [reach, reach, 0], [-reach, reach, 0]], np.float32)
    scene.add_triangles(ground, np.array([[0, 1, 2], [0, 2, 3]], np.uint32))
    points = []
    for camera in truth["cameras"]:
        k = np.asarray(camera["k"], float)
        world_to_camera = np.asarray(camera["world_to_camera"], float)
        rotation, translation = world_to_camera[:3, :3], world_to_camera[:3, 3]
        columns, rows = np.meshgrid(np.arange(0, camera["width"], pixel_step) + 0.5,
                                    np.arange(0, camera["height"], pixel_step) + 0.5)
        directions = np.stack([(columns - k[0, 2]) / k[0, 0], (rows - k[1, 2]) / k[1, 1], np.ones_like(columns)],
                              axis=-1).reshape(-1, 3) @ rotation
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        centre = -rotation.T @ translation
        rays = np.column_stack([np.broadcast_to(centre, directions.shape), directions]).astype(np.float32)
        distance = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
        hit = np.isfinite(distance)
        points.append(centre + directions[hit] * distance[hit, None])
    return np.concatenate(points) if points else np.zeros((0, 3))


def ideal_volume_error(truth: dict, surface: tuple[np.ndarray, np.ndarray], cell_height: str = "mean",
                       base: str = "polygon", pixel_step: int = 4) -> float:
    """The bulk volume error (%) the measure of evaluate_metric_cloud gives on the orbit's
    perfect depth maps (ideal_depth_cloud): the measure's own bias on this capture, which no
    reconstruction can be expected to beat."""
    _, _, error = volume_against_truth(ideal_depth_cloud(truth, surface, pixel_step), *surface, truth["roi_m"],
                                       cell_height=cell_height, base=base)
    return error
