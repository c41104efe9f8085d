"""Images in, metric coloured stockpile cloud out (seed ch. 6 and 10), no ROS:
SfM (pycolmap) -> scale and ground frame (field markers, or the ball) -> dense stereo in
metres (CPU SGBM + fusion, or COLMAP patch-match with CUDA) -> voxel thinning -> optional
ground removal and density normalisation for the segmentation stage.

A failed stage gives `ok = False` and a message saying what failed; a cloud is only
returned in metres, unless the caller asked for `scale_reference="none"`, where it is in
SfM units and labelled so (frame "sfm_unscaled").
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from agg_core.cloudprep import remove_ground, thin_to_density
from agg_core.rig import MARKER_BLUE_RED_M, MARKER_HEIGHT_M, STOCKPILE_BALL_DIAMETER_M

from agg_recon3d.core.dense import (
    FUSION_FIELDS,
    DenseConfig,
    colmap_has_cuda,
    dense_colmap,
    fuse_depth_maps,
    stereo_depth_maps,
)
from agg_recon3d.core.markers import (
    MarkerConfig,
    MarkerFrame,
    ball_scale,
    detect_ball,
    detect_markers,
    solve_marker_frame,
)
from agg_recon3d.core.sfm import SfmConfig, SfmResult, SfmView, run_sfm

__all__ = ["SCALE_REFERENCES", "Reconstruction", "ReconstructionConfig", "ReconstructionParameters", "reconstruct",
           "reconstruct_fusion_variants", "transform_sfm"]

SCALE_REFERENCES = ("markers", "ball", "poses", "none")


@dataclass(frozen=True)
class ReconstructionConfig:
    sfm: SfmConfig = SfmConfig()
    dense: DenseConfig = DenseConfig()
    scale_reference: str = "markers"     # markers | ball | poses (the views' known centres) | none
    dense_method: str = "auto"           # auto (COLMAP patch-match with CUDA, else CPU) | cpu | colmap
    markers: MarkerConfig = MarkerConfig()
    ball_diameter_m: float = STOCKPILE_BALL_DIAMETER_M
    voxel_m: float = 0.002               # fused points merged per voxel of this edge (m)
    remove_ground: bool = False
    ground_distance_m: float = 0.01      # RANSAC inlier distance of the ground plane
    ground_height_m: float = 0.01        # points up to this above the plane are ground
    density_per_m2: float = 0.0          # thin to this surface density (0: keep)
    crop_radius_m: float = 0.0           # keep points within this horizontal distance of the pile centre (0: all)
    pile_min_height_m: float = 0.03      # the pile centre: median x, y of the points this high above the ground

    def __post_init__(self):
        if self.scale_reference not in SCALE_REFERENCES:
            raise ValueError(f"scale_reference={self.scale_reference!r}: one of {', '.join(SCALE_REFERENCES)}")
        if self.dense_method not in ("auto", "cpu", "colmap"):
            raise ValueError(f"dense_method={self.dense_method!r}: auto, cpu or colmap")


@dataclass(frozen=True)
class ReconstructionParameters:
    """The reconstruction's flat, user-facing settings: the multi-view node's parameters and a
    graph file's, with the node's defaults. `config()` builds the nested configuration, so
    the node and the evaluation of a graph (`agg eval stockpile --orbits`) read a graph's
    settings the same way."""
    scale_reference: str = "markers"
    marker_layout: str = "field"
    blue_red_m: float = MARKER_BLUE_RED_M
    blue_yellow_m: float = 2.2627
    marker_height_m: float = MARKER_HEIGHT_M
    turntable_side_m: float = 0.25
    ball_diameter_m: float = STOCKPILE_BALL_DIAMETER_M
    matching: str = "auto"
    max_image_size: int = 1600
    sfm_threads: int = -1             # -1: every core; 1: the same poses every run (COLMAP's threads race)
    dense_method: str = "auto"
    dense_scale: float = 0.5
    dense_min_consistent_views: int = 2
    dense_depth_tolerance: float = 0.005
    dense_average: bool = False
    dense_max_free_space_violations: int = -1
    dense_free_space_support_ratio: float = 0.0
    dense_max_disparities: int = DenseConfig.max_disparities
    voxel_m: float = 0.002
    remove_ground: bool = False
    ground_height_m: float = 0.01
    density_per_m2: float = 0.0
    crop_radius_m: float = 0.0

    def config(self) -> ReconstructionConfig:
        """The nested configuration; ValueError names a bad setting."""
        return ReconstructionConfig(
            sfm=SfmConfig(matching=self.matching, max_image_size=self.max_image_size, threads=self.sfm_threads),
            dense=DenseConfig(scale=self.dense_scale, min_consistent_views=self.dense_min_consistent_views,
                              depth_tolerance=self.dense_depth_tolerance, average_consistent=self.dense_average,
                              max_free_space_violations=self.dense_max_free_space_violations,
                              free_space_support_ratio=self.dense_free_space_support_ratio,
                              max_disparities=self.dense_max_disparities),
            scale_reference=self.scale_reference, dense_method=self.dense_method,
            markers=MarkerConfig(layout=self.marker_layout, blue_red_m=self.blue_red_m, blue_yellow_m=self.blue_yellow_m,
                                 marker_height_m=self.marker_height_m, turntable_side_m=self.turntable_side_m),
            ball_diameter_m=self.ball_diameter_m, voxel_m=self.voxel_m, remove_ground=self.remove_ground,
            ground_height_m=self.ground_height_m, density_per_m2=self.density_per_m2, crop_radius_m=self.crop_radius_m)


@dataclass
class Reconstruction:
    ok: bool
    message: str
    frame: str                           # "markers" (ground frame), "poses" (the known centres' frame),
                                         # "sfm_scaled" (ball), "sfm_unscaled"
    sfm: SfmResult
    xyz: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    rgb: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.uint8))
    cameras: dict[str, np.ndarray] = field(default_factory=dict)    # camera-to-frame (4, 4)
    markers: MarkerFrame | None = None
    scale: float = float("nan")          # metres per SfM unit
    scale_residual: float = float("nan")
    report: dict = field(default_factory=dict)


def transform_sfm(sfm: SfmResult, transform: np.ndarray) -> SfmResult:
    """The SfM result in another frame: x' = s R x + t (`transform` = [[sR, t], [0, 1]]).
    Camera coordinates scale by s, so depths come out in the new units."""
    scale = float(np.cbrt(np.linalg.det(transform[:3, :3])))
    rotation = transform[:3, :3] / scale
    shift = transform[:3, 3]
    out = replace(sfm, rotations={}, translations={})
    for name in sfm.registered:
        r, t = sfm.rotations[name], sfm.translations[name]
        out.rotations[name] = r @ rotation.T
        out.translations[name] = scale * t - r @ rotation.T @ shift
    out.sparse_xyz = sfm.sparse_xyz @ transform[:3, :3].T + shift
    return out


def align_to_known_centres(sfm: SfmResult, known: dict[str, np.ndarray]) -> tuple[np.ndarray, float] | None:
    """The similarity x' = s R x + t taking the SfM camera centres onto `known` (the same
    cameras' centres in a world frame, from a UAV's GNSS/INS on /tf), least squares over all
    (Umeyama's method, Open3D's point-to-point estimation with scaling), and its residual: the
    RMS distance after alignment over the RMS spread of the known centres. None with fewer
    than three centres or ones (nearly) in a line."""
    import open3d as o3d

    names = sorted(known)
    if len(names) < 3:
        return None
    target = np.asarray([known[n] for n in names], dtype=np.float64)
    source = np.asarray([sfm.centre(n) for n in names], dtype=np.float64)
    spread = np.linalg.svd(target - target.mean(axis=0), compute_uv=False)
    if spread[1] < 1e-3 * max(spread[0], 1e-12):
        return None
    estimator = o3d.pipelines.registration.TransformationEstimationPointToPoint(with_scaling=True)
    pairs = o3d.utility.Vector2iVector(np.stack([np.arange(len(names))] * 2, axis=1))
    transform = estimator.compute_transformation(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source)),
                                                 o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target)), pairs)
    moved = source @ transform[:3, :3].T + transform[:3, 3]
    rms = float(np.sqrt(np.mean(np.sum((moved - target) ** 2, axis=1))))
    scale_of_target = float(np.sqrt(np.mean(np.sum((target - target.mean(axis=0)) ** 2, axis=1))))
    return np.asarray(transform), rms / scale_of_target


def _camera_poses(sfm: SfmResult) -> dict[str, np.ndarray]:
    poses = {}
    for name in sfm.registered:
        pose = np.eye(4)
        pose[:3, :3] = sfm.rotations[name].T
        pose[:3, 3] = sfm.centre(name)
        poses[name] = pose
    return poses


def reconstruct(views: list[SfmView], config: ReconstructionConfig = ReconstructionConfig()) -> Reconstruction:
    return reconstruct_fusion_variants(views, config, [config.dense])[0]


def reconstruct_fusion_variants(views: list[SfmView], config: ReconstructionConfig,
                                variants: list[DenseConfig]) -> list[Reconstruction]:
    """What `reconstruct` gives under each of `variants` (dense settings that differ from
    `config.dense` only in the fusion's, dense.FUSION_FIELDS), for the cost of one: the SfM,
    the metric frame and, on the CPU path, the depth maps are shared; only the fusion is run
    per variant (a fusion setting chosen on validation data from one reconstruction)."""
    if not variants:
        raise ValueError("no fusion variants")
    for variant in variants:
        differing = [name for name in vars(variant) if name not in FUSION_FIELDS
                     and getattr(variant, name) != getattr(config.dense, name)]
        if differing:
            raise ValueError(f"fusion variant differs from the reconstruction's dense settings in {differing}: "
                             f"only {', '.join(FUSION_FIELDS)} may vary")
    method = config.dense_method
    if method == "auto":
        method = "colmap" if colmap_has_cuda() else "cpu"
    if method == "colmap" and len(variants) > 1:
        # COLMAP's stereo fusion has its own settings: every variant would be the same cloud
        raise ValueError("fusion variants need the CPU dense stereo (dense_method cpu): COLMAP's fusion does not "
                         f"read {', '.join(FUSION_FIELDS[:-1])}")
    if method == "colmap":      # COLMAP's MVS reads the SfM workspace from disk
        with tempfile.TemporaryDirectory(prefix="agg_mvs_") as workspace:
            return _reconstruct(views, config, method, Path(workspace), variants)
    return _reconstruct(views, config, method, None, variants)


def _reconstruct(views: list[SfmView], config: ReconstructionConfig, method: str, workspace: Path | None,
                 variants: list[DenseConfig]) -> list[Reconstruction]:
    registered = _register(views, config, workspace)
    if registered.transform is None:
        return [registered.result for _ in variants]
    stereo = None
    results = []
    for variant in variants:
        result = replace(registered.result, report=dict(registered.result.report))
        timings = result.report["timings"] = dict(result.report["timings"])
        started = time.perf_counter()
        voxel = config.voxel_m if result.frame != "sfm_unscaled" else 0.0
        if method == "colmap":
            dense = dense_colmap(result.sfm, registered.transform, replace(variant, voxel=voxel))
        else:
            if stereo is None:
                stereo = stereo_depth_maps(views, registered.metric, variant)
            dense = fuse_depth_maps(stereo, registered.metric, replace(variant, voxel=voxel))
        timings["dense_s"] = time.perf_counter() - started
        results.append(_finish(result, dense, config, method, len(views)))
    return results


@dataclass
class _Registered:
    result: Reconstruction               # registered and in its frame, no cloud yet
    transform: np.ndarray | None = None  # SfM -> frame; None: failed before the dense stage
    metric: SfmResult | None = None      # the SfM result in the frame


def _register(views: list[SfmView], config: ReconstructionConfig, workspace: Path | None) -> _Registered:
    timings = {}
    started = time.perf_counter()
    sfm = run_sfm(views, config.sfm, workdir=workspace)
    timings["sfm_s"] = time.perf_counter() - started
    report = {"images": len(views), "registered": len(sfm.registered), "unregistered": list(sfm.unregistered),
              "reprojection_error_px": sfm.reprojection_error_px, "sparse_points": int(len(sfm.sparse_xyz)),
              "matching": sfm.matching, "scale_reference": config.scale_reference, "timings": timings}
    result = Reconstruction(False, sfm.message, "sfm_unscaled", sfm, report=report)
    if not sfm.ok:
        return _Registered(result)
    by_name = {v.name: v for v in views}
    transform = np.eye(4)
    if config.scale_reference == "markers":
        detections = {n: detect_markers(by_name[n].rgb, config.markers) for n in sfm.registered}
        frame = solve_marker_frame(sfm, detections, config.markers)
        result.markers = frame
        report.update(scale_m_per_unit=frame.scale, scale_residual=frame.scale_residual,
                      marker_views=frame.views_used, marker_reprojection_px=frame.reprojection_px,
                      ambiguous_marker_images=sorted(n for n, d in detections.items()
                                                     if any(m.candidates > 1 for m in d.values())))
        if not frame.ok:
            result.message = frame.message
            return _Registered(result)
        transform, result.frame = frame.transform, "markers"
        result.scale, result.scale_residual = frame.scale, frame.scale_residual
    elif config.scale_reference == "ball":
        balls = {n: b for n in sfm.registered if (b := detect_ball(by_name[n].rgb, config.markers)) is not None}
        solved = ball_scale(sfm, balls, config.ball_diameter_m) if len(balls) >= 2 else None
        if solved is None:
            result.message = f"calibration ball found in {len(balls)} registered images and not triangulated: no metric scale"
            return _Registered(result)
        result.scale, result.scale_residual, used = solved
        report.update(scale_m_per_unit=result.scale, scale_residual=result.scale_residual, ball_views=used)
        transform = np.diag([result.scale] * 3 + [1.0])
        result.frame = "sfm_scaled"
    elif config.scale_reference == "poses":
        known = {n: by_name[n].known_centre for n in sfm.registered if by_name[n].known_centre is not None}
        solved = align_to_known_centres(sfm, known)
        report.update(pose_views=len(known))
        if solved is None:
            result.message = (f"{len(known)} registered images have a known camera centre, spread too little: no "
                              "metric frame from the poses (3 or more, not in a line, are needed)")
            return _Registered(result)
        transform, result.scale_residual = solved
        result.scale = float(np.cbrt(np.linalg.det(transform[:3, :3])))
        report.update(scale_m_per_unit=result.scale, scale_residual=result.scale_residual)
        result.frame = "poses"
    metric = transform_sfm(sfm, transform)
    result.cameras = _camera_poses(metric)
    return _Registered(result, transform, metric)


def _finish(result: Reconstruction, dense, config: ReconstructionConfig, method: str, images: int) -> Reconstruction:
    """The fused cloud cropped, its ground removed and thinned as configured."""
    report, timings, sfm = result.report, result.report["timings"], result.sfm
    xyz, rgb = dense.xyz, dense.rgb
    report.update(stereo_pairs=dense.pairs_matched, stereo_pairs_range_clipped=dense.pairs_range_clipped,
                  fused_points=int(len(xyz)), dense_method=method)
    if config.crop_radius_m > 0 and len(xyz):
        # the marker frame has z up from the ground: the pile is what stands above it (the
        # other frames have no known up: crop around their origin)
        centre = np.zeros(2)
        standing = xyz[:, 2] > config.pile_min_height_m
        if result.frame in ("markers", "poses") and standing.sum() >= 100:
            centre = np.median(xyz[standing, :2], axis=0)
        keep = np.linalg.norm(xyz[:, :2] - centre, axis=1) <= config.crop_radius_m
        report["crop_centre_m"] = centre.tolist()
        xyz, rgb = xyz[keep], rgb[keep]
    if config.remove_ground and len(xyz):
        keep = remove_ground(xyz, config.ground_distance_m, height_m=config.ground_height_m)
        report["ground_points_removed"] = int((~keep).sum())
        xyz, rgb = xyz[keep], rgb[keep]
    if config.density_per_m2 > 0 and len(xyz):
        keep = thin_to_density(xyz, config.density_per_m2)
        xyz, rgb = xyz[keep], rgb[keep]
    result.xyz, result.rgb = xyz, rgb
    report["points"] = int(len(xyz))
    timings["total_s"] = sum(timings.values())
    if len(xyz) == 0:
        result.message = "dense stereo matched no points (no stereo partners within 5-40 degrees, or no texture)"
        return result
    result.ok = True
    result.message = (f"{len(sfm.registered)}/{images} images registered, {len(xyz)} points in frame "
                      f"{result.frame}")
    return result
