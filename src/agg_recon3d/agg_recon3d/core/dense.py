"""Dense multi-view stereo on the CPU from SfM poses (pycolmap's patch-match stereo needs
CUDA; `dense_colmap` uses it when pycolmap was built with CUDA).

CPU path, per reference image:
1. neighbours: the registered views whose optical axes make 5-40 degrees with the reference
   (enough baseline for depth, little enough perspective change for block matching);
2. each (reference, neighbour) pair rectified from the poses (OpenCV stereoRectify) and
   matched by semi-global block matching (OpenCV SGBM), the disparity search range taken
   from the sparse SfM points the pair sees;
3. disparities back to depth in the reference camera, the pair maps merged (agreeing pixels
   averaged);
4. fusion with a geometric consistency check: a pixel's 3D point is kept only when at least
   `min_consistent_views` other views' depth maps see the same depth there (relative
   tolerance), which removes the mismatches SGBM makes on occlusions and textureless areas;
   with `average_consistent` the kept point is the mean of its own and the agreeing views'
   points (as COLMAP's stereo fusion does), so the surface comes out as one layer rather
   than one noisy copy per view.
No maintained library offers CPU multi-view stereo from known poses in Python (OpenMVS and
COLMAP's CPU fallback are not packaged here), hence this composition of OpenCV steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from agg_recon3d.core.sfm import SfmResult, SfmView

__all__ = ["FUSION_FIELDS", "DenseCloud", "DenseConfig", "StereoDepths", "choose_neighbours", "colmap_has_cuda",
           "dense_colmap", "dense_cpu", "fuse_depth_maps", "stereo_depth_maps"]


@dataclass(frozen=True)
class DenseConfig:
    scale: float = 0.5                   # images downscaled by this for matching (speed)
    neighbours: int = 2                  # stereo partners per reference image
    min_angle_deg: float = 5.0
    max_angle_deg: float = 40.0
    best_angle_deg: float = 15.0         # preferred angle between optical axes
    block_size: int = 5
    uniqueness: int = 5
    min_consistent_views: int = 2        # other views that must agree with a point
    depth_tolerance: float = 0.005       # relative depth agreement for consistency
    # cap of the SGBM search range (px at `scale`): above the spans full-resolution orbits need
    # (1600 x 1200 photos 15 degrees apart: 560-620 px); a pair whose range it clips cannot
    # match its nearest pixels, and is counted (StereoDepths.pairs_range_clipped)
    max_disparities: int = 1024
    # fused point = mean of the agreeing views' points: more accurate, less complete (each
    # view's scatter also reaches true surface that the mean misses); through the stockpile
    # chain the thinner rock surfaces give better sizes (graphs/uav_stockpile.yaml turns it on)
    average_consistent: bool = False
    # a fused point is dropped when more than this many other views see past it (their depth
    # at its pixel beyond it by over 2 x depth_tolerance): it lies in their free space, as the
    # points a block matcher fattens a rock with over the ground beside it do (visibility-based
    # fusion, Merrell et al. 2007); -1: never
    max_free_space_violations: int = -1
    # ... plus this fraction of the views that agree with it: a point seen by many views
    # survives a stray wrong depth in one more of them (0: the strict count above)
    free_space_support_ratio: float = 0.0
    voxel: float = 0.0                   # output thinning edge in pose units (0: none)

    def __post_init__(self):
        if not 0.1 <= self.scale <= 1.0:
            raise ValueError(f"scale={self.scale}: 0.1-1")
        if self.block_size % 2 == 0 or self.block_size < 3:
            raise ValueError(f"block_size={self.block_size}: odd, at least 3")
        if self.min_consistent_views < 1:
            raise ValueError(f"min_consistent_views={self.min_consistent_views}: at least 1")
        if not 0 < self.depth_tolerance < 0.1:
            raise ValueError(f"depth_tolerance={self.depth_tolerance}: relative, in (0, 0.1)")
        if self.max_disparities < 16 or self.max_disparities % 16:
            raise ValueError(f"max_disparities={self.max_disparities}: a multiple of 16, at least 16")
        if self.max_free_space_violations < -1:
            raise ValueError(f"max_free_space_violations={self.max_free_space_violations}: -1 (never) or more")
        if not 0 <= self.free_space_support_ratio <= 10:
            raise ValueError(f"free_space_support_ratio={self.free_space_support_ratio}: 0-10")


@dataclass
class DenseCloud:
    xyz: np.ndarray                      # (N, 3) in the poses' frame
    rgb: np.ndarray                      # (N, 3) uint8
    views: np.ndarray                    # (N,) consistent views per point (support)
    pairs_matched: int = 0
    depth_maps: dict[str, np.ndarray] = field(default_factory=dict)
    pairs_range_clipped: int = 0         # pairs whose disparity range the search cap cut short


def _axis(sfm: SfmResult, name: str) -> np.ndarray:
    return sfm.rotations[name][2]        # camera z (optical axis) in world = third row of R


def choose_neighbours(sfm: SfmResult, config: DenseConfig) -> dict[str, list[str]]:
    """Per registered view, up to `neighbours` partners ranked by closeness of their
    optical-axis angle to `best_angle_deg` within [min, max]."""
    partners = {}
    for name in sfm.registered:
        scored = []
        for other in sfm.registered:
            if other == name:
                continue
            angle = np.degrees(np.arccos(np.clip(_axis(sfm, name) @ _axis(sfm, other), -1, 1)))
            # baseline in the reference camera: SGBM matches along rows, so keep partners
            # beside the reference (rectification stays close to the original images)
            baseline = sfm.rotations[name] @ (sfm.centre(other) - sfm.centre(name))
            if abs(baseline[0]) < abs(baseline[1]):
                continue
            if config.min_angle_deg <= angle <= config.max_angle_deg:
                scored.append((abs(angle - config.best_angle_deg), other))
        partners[name] = [other for _, other in sorted(scored)[: config.neighbours]]
    return partners


def _scaled(view: SfmView, sfm: SfmResult, scale: float):
    k = sfm.intrinsics[view.name].copy()
    k[:2] *= scale
    h, w = view.rgb.shape[:2]
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    image = cv2.resize(view.rgb, size, interpolation=cv2.INTER_AREA) if scale != 1 else view.rgb
    mask = None
    if view.mask is not None:
        mask = cv2.resize(view.mask.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
    return image, k, mask


def _pair_depth(ref: str, other: str, images, sfm: SfmResult, config: DenseConfig) -> tuple[np.ndarray, bool] | None:
    """Depth map (reference camera z, pose units) of the reference from one rectified pair,
    NaN where unmatched, and whether the search cap clipped the pair's disparity range."""
    rgb1, k1, mask1 = images[ref]
    rgb2, k2, _ = images[other]
    h, w = rgb1.shape[:2]
    r1w, t1w = sfm.rotations[ref], sfm.translations[ref]
    r2w, t2w = sfm.rotations[other], sfm.translations[other]
    rotation = r2w @ r1w.T                          # camera 1 -> camera 2
    translation = (t2w - rotation @ t1w).reshape(3, 1)
    zero = np.zeros(5)
    rect1, rect2, proj1, proj2, q, _, _ = cv2.stereoRectify(k1, zero, k2, zero, (w, h), rotation, translation,
                                                            flags=cv2.CALIB_ZERO_DISPARITY, alpha=0)
    if abs(proj2[1, 3]) > abs(proj2[0, 3]):         # vertical rectification: not supported by SGBM
        return None
    # disparity range from the sparse points in front of both cameras
    xyz = sfm.sparse_xyz
    cam1 = xyz @ r1w.T + t1w
    cam2 = xyz @ r2w.T + t2w
    front = (cam1[:, 2] > 0) & (cam2[:, 2] > 0)
    rect_points = cam1[front] @ rect1.T
    u1 = proj1[0, 0] * rect_points[:, 0] / rect_points[:, 2] + proj1[0, 2]
    v1 = proj1[1, 1] * rect_points[:, 1] / rect_points[:, 2] + proj1[1, 2]
    inside = (u1 >= 0) & (u1 < w) & (v1 >= 0) & (v1 < h)
    if inside.sum() < 20:
        return None
    rect_points = rect_points[inside]
    disparity = -proj2[0, 3] / rect_points[:, 2] + (proj1[0, 2] - proj2[0, 2])
    # the partner left of the reference: mirror both images so it matches as the right one
    mirrored = proj2[0, 3] > 0
    if mirrored:
        disparity = -disparity
    low, high = np.percentile(disparity, [1, 99])
    margin = 0.15 * (high - low) + 8
    min_disparity = int(np.floor(low - margin))
    needed = int(np.ceil((high + margin - min_disparity) / 16.0)) * 16
    count = int(np.clip(needed, 16, config.max_disparities))
    # shift the partner's rectified image by the smallest disparity so SGBM searches from 0
    # (converging views have large disparities that would not fit a search from 0)
    shift = min_disparity if not mirrored else -min_disparity
    shifted2 = proj2.copy()
    shifted2[0, 2] += shift
    maps1 = cv2.initUndistortRectifyMap(k1, zero, rect1, proj1, (w, h), cv2.CV_32FC1)
    maps2 = cv2.initUndistortRectifyMap(k2, zero, rect2, shifted2, (w, h), cv2.CV_32FC1)
    grey1 = cv2.remap(cv2.cvtColor(rgb1, cv2.COLOR_RGB2GRAY), *maps1, cv2.INTER_LINEAR)
    grey2 = cv2.remap(cv2.cvtColor(rgb2, cv2.COLOR_RGB2GRAY), *maps2, cv2.INTER_LINEAR)
    block = config.block_size
    count = int(min(count, (w - block) // 16 * 16))
    clipped = count < needed
    matcher = cv2.StereoSGBM_create(minDisparity=0, numDisparities=count, blockSize=block,
                                    P1=8 * block * block, P2=32 * block * block, disp12MaxDiff=1,
                                    uniquenessRatio=config.uniqueness, speckleWindowSize=100, speckleRange=2,
                                    mode=cv2.STEREO_SGBM_MODE_SGBM)
    if mirrored:
        grey1, grey2 = np.ascontiguousarray(grey1[:, ::-1]), np.ascontiguousarray(grey2[:, ::-1])
    disparity_map = matcher.compute(grey1, grey2).astype(np.float32) / 16.0
    valid = disparity_map >= 0
    if mirrored:
        disparity_map, valid = shift - disparity_map[:, ::-1], valid[:, ::-1]
    else:
        disparity_map = disparity_map + shift
    points = cv2.reprojectImageTo3D(disparity_map, q)           # rectified camera 1 frame
    points = points[valid] @ rect1                              # back to camera 1 (rect1 is orthonormal)
    in_front = points[:, 2] > 0
    points = points[in_front]
    # z-buffer the points into the reference image grid
    u = np.round(k1[0, 0] * points[:, 0] / points[:, 2] + k1[0, 2]).astype(int)
    v = np.round(k1[1, 1] * points[:, 1] / points[:, 2] + k1[1, 2]).astype(int)
    ok = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    depth = np.full(h * w, np.inf, np.float32)
    np.minimum.at(depth, v[ok] * w + u[ok], points[ok, 2].astype(np.float32))
    depth[~np.isfinite(depth)] = np.nan
    depth = depth.reshape(h, w)
    if mask1 is not None:
        depth[~mask1] = np.nan
    return depth, clipped


def _merge_pair_depths(maps: list[np.ndarray], tolerance: float) -> np.ndarray:
    if len(maps) == 1:
        return maps[0]
    stack = np.stack(maps)
    median = np.nanmedian(stack, axis=0)
    agree = np.abs(stack - median) <= tolerance * median
    count = agree.sum(axis=0)
    merged = np.where(count > 0, np.nansum(np.where(agree, stack, 0), axis=0) / np.maximum(count, 1), np.nan)
    return merged.astype(np.float32)


#: the DenseConfig fields that only the fusion reads: variants differing in nothing else share
#: one set of depth maps (fuse_depth_maps)
FUSION_FIELDS = ("min_consistent_views", "average_consistent", "max_free_space_violations",
                 "free_space_support_ratio", "voxel")


@dataclass
class StereoDepths:
    """Every registered view's merged pair depth map (reference camera z, pose units; NaN
    where unmatched) with the downscaled image and intrinsics it was matched at."""
    images: dict[str, tuple]
    depths: dict[str, np.ndarray]
    pairs_matched: int
    pairs_range_clipped: int = 0


def stereo_depth_maps(views: list[SfmView], sfm: SfmResult, config: DenseConfig = DenseConfig()) -> StereoDepths:
    """Steps 1-3: the depth map of every registered view from its stereo partners."""
    import warnings

    by_name = {v.name: v for v in views}
    registered = [n for n in sfm.registered if n in by_name]
    images = {n: _scaled(by_name[n], sfm, config.scale) for n in registered}
    partners = choose_neighbours(sfm, config)
    depths: dict[str, np.ndarray] = {}
    pairs = clipped = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)          # all-NaN medians where nothing matched
        for name in registered:
            maps = []
            for other in partners.get(name, []):
                matched = _pair_depth(name, other, images, sfm, config)
                if matched is not None:
                    maps.append(matched[0])
                    pairs += 1
                    clipped += matched[1]
            if maps:
                depths[name] = _merge_pair_depths(maps, config.depth_tolerance * 2)
    return StereoDepths(images, depths, pairs, clipped)


def dense_cpu(views: list[SfmView], sfm: SfmResult, config: DenseConfig = DenseConfig(),
              keep_depth_maps: bool = False) -> DenseCloud:
    """Fused coloured cloud of the registered views, in the frame of `sfm`'s poses."""
    return fuse_depth_maps(stereo_depth_maps(views, sfm, config), sfm, config, keep_depth_maps)


def fuse_depth_maps(stereo: StereoDepths, sfm: SfmResult, config: DenseConfig = DenseConfig(),
                    keep_depth_maps: bool = False) -> DenseCloud:
    """Step 4: the depth maps fused into one cloud under `config`'s fusion settings
    (FUSION_FIELDS); the rest of `config` must be what the maps were matched with."""
    images, depths, pairs = stereo.images, stereo.depths, stereo.pairs_matched
    xyz_all, rgb_all, support_all = [], [], []
    for name, depth in depths.items():
        rgb, k, _ = images[name]
        h, w = depth.shape
        v, u = np.nonzero(np.isfinite(depth))
        z = depth[v, u]
        cam = np.stack([(u - k[0, 2]) * z / k[0, 0], (v - k[1, 2]) * z / k[1, 1], z], axis=1)
        world = (cam - sfm.translations[name]) @ sfm.rotations[name]      # R^T (x - t)
        support = np.zeros(len(world), int)
        violations = np.zeros(len(world), int)
        # the agreeing views' own points are averaged into the fused one (COLMAP's fusion does
        # the same): depth noise shrinks by the square root of the support instead of every
        # view adding its own noisy copy of the surface (a thick shell)
        fused_sum = world.copy()
        for other, other_depth in depths.items():
            if other == name:
                continue
            _, k2, _ = images[other]
            projected = world @ sfm.rotations[other].T + sfm.translations[other]
            zo = projected[:, 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                uo = np.round(k2[0, 0] * projected[:, 0] / zo + k2[0, 2])
                vo = np.round(k2[1, 1] * projected[:, 1] / zo + k2[1, 2])
            h2, w2 = other_depth.shape
            inside = (zo > 0) & (uo >= 0) & (uo < w2) & (vo >= 0) & (vo < h2)
            index = np.nonzero(inside)[0]
            seen = other_depth[vo[index].astype(int), uo[index].astype(int)]
            agree = np.abs(seen - zo[index]) <= config.depth_tolerance * zo[index]
            support[index[agree]] += 1
            violations[index[seen - zo[index] > 2 * config.depth_tolerance * zo[index]]] += 1
            if config.average_consistent:
                hit = index[agree]
                pixel_x, pixel_y, other_z = uo[hit], vo[hit], seen[agree]
                other_cam = np.stack([(pixel_x - k2[0, 2]) * other_z / k2[0, 0],
                                      (pixel_y - k2[1, 2]) * other_z / k2[1, 1], other_z], axis=1)
                fused_sum[hit] += (other_cam - sfm.translations[other]) @ sfm.rotations[other]
        keep = support >= config.min_consistent_views
        if config.max_free_space_violations >= 0:
            keep &= violations <= config.max_free_space_violations + config.free_space_support_ratio * support
        if config.average_consistent:
            world = fused_sum / (support[:, None] + 1)
        xyz_all.append(world[keep])
        rgb_all.append(rgb[v[keep], u[keep]])
        support_all.append(support[keep])
    if not xyz_all:
        return DenseCloud(np.zeros((0, 3)), np.zeros((0, 3), np.uint8), np.zeros(0, int), pairs,
                          pairs_range_clipped=stereo.pairs_range_clipped)
    xyz = np.concatenate(xyz_all)
    rgb = np.concatenate(rgb_all).astype(np.uint8)
    support = np.concatenate(support_all)
    if config.voxel > 0 and len(xyz):
        xyz, rgb, support = _voxel_mean(xyz, rgb, support, config.voxel)
    return DenseCloud(xyz, rgb, support, pairs, depths if keep_depth_maps else {}, stereo.pairs_range_clipped)


def _voxel_mean(xyz, rgb, support, voxel):
    # Open3D's voxel_down_sample averages points and colours too, but drops the per-point
    # support (consistent views), which is kept here as the voxel's best
    cells = np.floor(xyz / voxel).astype(np.int64)
    _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    def mean(values):
        total = np.zeros((len(counts), values.shape[1]))
        np.add.at(total, inverse, values)
        return total / counts[:, None]
    best = np.zeros(len(counts), int)
    np.maximum.at(best, inverse, support)
    return mean(xyz), np.round(mean(rgb.astype(float))).astype(np.uint8), best


def colmap_has_cuda() -> bool:
    import pycolmap

    return bool(getattr(pycolmap, "has_cuda", False))


def dense_colmap(sfm: SfmResult, transform: np.ndarray, config: DenseConfig = DenseConfig()) -> DenseCloud:
    """COLMAP's patch-match stereo and fusion (CUDA builds of pycolmap only) on the SfM
    workspace (run_sfm with a workdir); the fused cloud mapped by `transform` (SfM -> frame)."""
    import open3d as o3d
    import pycolmap

    if not colmap_has_cuda():
        raise RuntimeError("pycolmap was built without CUDA: patch-match stereo is not available (use dense_cpu)")
    if sfm.workspace is None:
        raise ValueError("dense_colmap needs the SfM workspace (run_sfm with a workdir)")
    dense = sfm.workspace / "dense"
    pycolmap.undistort_images(dense, sfm.workspace / "model", sfm.workspace / "images")
    pycolmap.patch_match_stereo(dense)
    pycolmap.stereo_fusion(dense / "fused.ply", dense, output_type="PLY")
    cloud = o3d.io.read_point_cloud(str(dense / "fused.ply"))
    xyz = np.asarray(cloud.points) @ transform[:3, :3].T + transform[:3, 3]
    rgb = (np.asarray(cloud.colors) * 255).round().astype(np.uint8) if cloud.has_colors() else np.zeros((len(xyz), 3), np.uint8)
    support = np.full(len(xyz), 2)
    if config.voxel > 0 and len(xyz):
        xyz, rgb, support = _voxel_mean(xyz, rgb, support, config.voxel)
    return DenseCloud(xyz, rgb, support, 0)
