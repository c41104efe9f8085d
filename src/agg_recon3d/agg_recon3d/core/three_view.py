"""Three-view volumetric reconstruction of one rock (seed ch. 4.3).

From the top, front and side silhouettes of a rock and of a calibration ball of known
diameter:
  1. each rock silhouette is scaled by its own view's ball (unequal distances and zoom);
  2. orthogonality calibration: the six silhouette extents give the three orthogonal
     dimensions by least squares, A x = b (the seed's eq. 4-5/4-6, A built from the rig's
     view layout);
  3. each silhouette is resized to its two calibrated dimensions and extruded along the
     third; the intersection is the voxel body (the visual hull of three orthographic views);
  4. volume from the voxel ratio to the ball reconstructed the same way, times the ball's
     true volume;
  5. corrections, reported separately from the raw value: c1 = 0.954 (systematic
     overestimation of a three-view hull) and c2 = (1 - (t - 1) / (t r_ball - 1))^3
     (resolution: the detected boundary is about one pixel inside the true one), with
     t = r_rock / r_ball from the voxel ratio and r_ball the ball's radius in pixels.
The hand-measurement method the seed compares against (a cuboid of three midway
dimensions) is computed from the same calibrated silhouettes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
import skimage.measure
from agg_core.errors import AggError
from agg_core.morphology2d import Morphology2D, morphology_of_mask
from agg_core.morphology3d import Morphology3D, morphology_of_mesh
from agg_core.rig import CONVEYOR_BALL_DIAMETER_M, THREE_VIEW_AXES

__all__ = ["BallCalibration", "Correction", "ThreeViewConfig", "ThreeViewError", "ThreeViewResult",
           "design_matrix", "reconstruct", "resolution_correction"]

AXES = "xyz"
#: the seed's empirical factor for the systematic overestimation of three-view hulls
SYSTEMATIC_CORRECTION = 0.954


class ThreeViewError(AggError, ValueError):
    """A triplet that cannot be reconstructed; `view` names the view at fault (or "")."""

    def __init__(self, view: str, reason: str):
        super().__init__(f"{view}: {reason}" if view else reason)
        self.view = view
        self.reason = reason


@dataclass(frozen=True)
class ThreeViewConfig:
    ball_diameter_m: float = CONVEYOR_BALL_DIAMETER_M   # 1.5 in. white ball (seed ch. 4)
    specific_gravity: float = 2.65
    systematic_correction: float = SYSTEMATIC_CORRECTION
    resolution_correction: bool = True
    voxels_long_side: int = 160                     # voxel grid resolution along the longest dimension
    view_axes: dict = field(default_factory=lambda: dict(THREE_VIEW_AXES))


@dataclass(frozen=True)
class Correction:
    name: str
    factor: float
    detail: str


@dataclass
class BallCalibration:
    """The calibration ball's silhouette in each view (from a calibration triplet or from
    the rock's own triplet)."""

    masks: dict[str, np.ndarray]
    source: str = "calibration_triplet"             # or "in_view"

    def diameter_px(self, view: str) -> float:
        return float(2 * np.sqrt(self.masks[view].sum() / np.pi))

    def save(self, path) -> None:
        """Atomically (a restarted node must never read half a file)."""
        import os
        from pathlib import Path

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(temporary, source=np.array(self.source), views=np.array(list(self.masks)),
                            **{f"mask_{v}": np.packbits(m) for v, m in self.masks.items()},
                            **{f"shape_{v}": np.array(m.shape) for v, m in self.masks.items()})
        os.replace(temporary, path)

    @staticmethod
    def load(path) -> BallCalibration:
        with np.load(path) as data:
            masks = {}
            for view in data["views"]:
                shape = tuple(int(v) for v in data[f"shape_{view}"])
                masks[str(view)] = np.unpackbits(data[f"mask_{view}"], count=int(np.prod(shape))).reshape(shape).astype(bool)
            return BallCalibration(masks, str(data["source"]))


@dataclass
class ThreeViewResult:
    views: list[str]
    scale_m_per_px: dict[str, float]
    view_morphology: dict[str, Morphology2D]
    dimensions_m: np.ndarray                        # calibrated orthogonal dimensions (x0, y0, z0)
    extents_m: np.ndarray                           # the six silhouette extents b
    orthogonality_residual_m: float                 # rms of A x* - b
    voxel_size_m: float
    voxel_count: int
    ball_voxel_count: int
    raw_volume_m3: float
    corrections: list[Correction]
    volume_m3: float
    mass_kg: float
    density_kg_m3: float
    midway_dimensions_m: np.ndarray                 # hand-measurement dimensions
    cuboid_volume_m3: float                         # hand-measurement volume a * b * c
    morphology: Morphology3D | None
    ball_diameter_px: dict[str, float]
    calibration_source: str
    body: np.ndarray = field(repr=False, default=None)   # (nx, ny, nz) bool voxel body


def _parse_axis(spec: str) -> tuple[int, int]:
    spec = spec.strip()
    sign = -1 if spec.startswith("-") else 1
    name = spec.lstrip("+-")
    if name not in AXES or len(name) != 1:
        raise ThreeViewError("", f"bad view axis {spec!r}: expected one of +x -x +y -y +z -z")
    return AXES.index(name), sign


def design_matrix(view_axes: dict) -> np.ndarray:
    """The seed's A (6 x 3): rows (w_view, h_view) per view, 1 where the image axis lies
    along x0, y0 or z0. Each dimension must be seen by exactly two views."""
    rows = []
    for u, v in view_axes.values():
        for spec in (u, v):
            row = np.zeros(3)
            row[_parse_axis(spec)[0]] = 1
            rows.append(row)
    a = np.asarray(rows)
    if not np.all(a.sum(axis=0) == 2):
        raise ThreeViewError("", f"view layout {view_axes} does not see each of x, y, z in exactly two views")
    return a


def resolution_correction(t: float, ball_radius_px: float) -> float:
    """The seed's c2 (eq. 4-13)."""
    return float((1 - (t - 1) / (t * ball_radius_px - 1)) ** 3)


def _crop(mask: np.ndarray) -> np.ndarray:
    ys, xs = np.nonzero(mask)
    return mask[ys.min():ys.max() + 1, xs.min():xs.max() + 1]


def _calibrated_silhouettes(crops: dict[str, np.ndarray], view_axes: dict, shape: tuple[int, int, int]) -> dict:
    """Each cropped silhouette resized to its two calibrated dimensions (in voxels) and
    oriented so that its indices run along the +axes: {view: (axis_i, axis_j, (n_i, n_j) bool)}
    with axis_i < axis_j."""
    out = {}
    for view, (u, v) in view_axes.items():
        (iu, su), (iv, sv) = _parse_axis(u), _parse_axis(v)
        image = crops[view].astype(np.float32)           # rows along v, columns along u
        resized = cv2.resize(image, (shape[iu], shape[iv]), interpolation=cv2.INTER_AREA) >= 0.5
        grid = resized.T                                 # (u, v)
        if su < 0:
            grid = grid[::-1, :]
        if sv < 0:
            grid = grid[:, ::-1]
        if iu > iv:
            grid, iu, iv = grid.T, iv, iu
        out[view] = (iu, iv, grid)
    return out


def _carve(silhouettes: dict, shape: tuple[int, int, int]) -> np.ndarray:
    body = np.ones(shape, bool)
    for i, j, grid in silhouettes.values():
        index = [None, None, None]
        index[i], index[j] = slice(None), slice(None)
        body &= grid[tuple(index)]
    return body


def _midway_dimensions(silhouettes: dict, voxel: float) -> np.ndarray:
    """Hand measurement: along each axis, the silhouette's extent through the middle of the
    other axis, averaged over the two views that see the axis."""
    lengths = [[], [], []]
    for i, j, grid in silhouettes.values():
        for axis, plane in ((i, grid), (j, grid.T)):
            middle = plane[:, plane.shape[1] // 2]
            filled = np.nonzero(middle)[0]
            lengths[axis].append((filled.max() - filled.min() + 1) * voxel if len(filled) else 0.0)
    return np.array([np.mean(v) for v in lengths])


def _body_morphology(body: np.ndarray, voxel: float) -> Morphology3D | None:
    padded = np.pad(body, 2).astype(np.float32)   # zeros on every sampled layer at step 2
    try:
        # every second voxel: a quarter of the faces, the indices change by well under 1%
        vertices, faces, _, _ = skimage.measure.marching_cubes(padded, 0.5, spacing=(voxel,) * 3, step_size=2)
        return morphology_of_mesh(vertices, faces)
    except Exception:   # a degenerate body (a few voxels) has no closed surface to measure
        return None


def reconstruct(rock_masks: dict[str, np.ndarray], calibration: BallCalibration,
                config: ThreeViewConfig = ThreeViewConfig()) -> ThreeViewResult:
    """Volume and morphology of the rock from its three silhouettes (full-image bool masks)."""
    views = list(config.view_axes)
    for view in views:
        if view not in rock_masks or not np.any(rock_masks[view]):
            raise ThreeViewError(view, "no rock silhouette")
        if view not in calibration.masks or not np.any(calibration.masks[view]):
            raise ThreeViewError(view, "no calibration ball silhouette")
    a = design_matrix(config.view_axes)
    diameters = {v: calibration.diameter_px(v) for v in views}
    scale = {v: config.ball_diameter_m / diameters[v] for v in views}
    crops = {v: _crop(np.asarray(rock_masks[v], bool)) for v in views}
    ball_crops = {v: _crop(np.asarray(calibration.masks[v], bool)) for v in views}
    extents = np.array([size * scale[v] for v in views for size in (crops[v].shape[1], crops[v].shape[0])])
    dimensions, *_ = np.linalg.lstsq(a, extents, rcond=None)
    residual = float(np.sqrt(np.mean((a @ dimensions - extents) ** 2)))
    voxel = float(dimensions.max() / config.voxels_long_side)
    shape = tuple(max(1, int(round(d / voxel))) for d in dimensions)
    silhouettes = _calibrated_silhouettes(crops, config.view_axes, shape)
    body = _carve(silhouettes, shape)

    # the ball through the same steps at the same voxel size
    ball_extents = np.array([size * scale[v] for v in views for size in (ball_crops[v].shape[1], ball_crops[v].shape[0])])
    ball_dimensions, *_ = np.linalg.lstsq(a, ball_extents, rcond=None)
    ball_shape = tuple(max(1, int(round(d / voxel))) for d in ball_dimensions)
    ball_body = _carve(_calibrated_silhouettes(ball_crops, config.view_axes, ball_shape), ball_shape)
    count, ball_count = int(body.sum()), int(ball_body.sum())
    if count == 0 or ball_count == 0:
        raise ThreeViewError("", "the silhouettes do not intersect in a body")
    ball_volume = np.pi / 6 * config.ball_diameter_m**3
    raw_volume = count / ball_count * ball_volume

    corrections = [Correction("systematic", config.systematic_correction,
                              "three-view hulls overestimate; the seed's empirical factor c1")]
    if config.resolution_correction:
        t = (raw_volume / ball_volume) ** (1 / 3)
        ball_radius_px = float(np.mean(list(diameters.values())) / 2)
        c2 = resolution_correction(t, ball_radius_px)
        corrections.append(Correction("resolution", c2, f"c2(t={t:.2f}, r_ball={ball_radius_px:.1f} px), seed eq. 4-13"))
    volume = raw_volume * float(np.prod([c.factor for c in corrections]))
    density = config.specific_gravity * 1000.0
    midway = _midway_dimensions(silhouettes, voxel)
    return ThreeViewResult(
        views=views, scale_m_per_px=scale,
        view_morphology={v: morphology_of_mask(rock_masks[v], scale[v]) for v in views},
        dimensions_m=dimensions, extents_m=extents, orthogonality_residual_m=residual, voxel_size_m=voxel,
        voxel_count=count, ball_voxel_count=ball_count, raw_volume_m3=float(raw_volume), corrections=corrections,
        volume_m3=float(volume), mass_kg=float(volume * density), density_kg_m3=density,
        midway_dimensions_m=midway, cuboid_volume_m3=float(np.prod(midway)),
        morphology=_body_morphology(body, voxel), ball_diameter_px=diameters, calibration_source=calibration.source,
        body=body)
