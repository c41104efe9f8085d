"""Structure from motion of an image set with pycolmap (seed ch. 6 and 10): SIFT on the CPU,
sequential matching for image streams or exhaustive matching for small sets, incremental
mapping, with per-image foreground masks so masked-out pixels give no features (the seed
masks the background so bundle adjustment only sees the object).

Known intrinsics (CameraInfo) are used as a PINHOLE camera and held fixed; images with lens
distortion are undistorted first (OpenCV), so every later stage is pinhole. Poses come out
in COLMAP's arbitrary SfM frame and scale; `markers.solve_marker_frame` makes them metric.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

__all__ = ["SfmConfig", "SfmResult", "SfmView", "run_sfm", "undistort_view"]


@dataclass
class SfmView:
    """One input image: rgb (H, W, 3) uint8, k (3, 3) px, distortion (plumb_bob k1 k2 p1 p2 k3
    or empty), mask (H, W) bool (True = may give features) or None, a unique name."""

    name: str
    rgb: np.ndarray
    k: np.ndarray
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mask: np.ndarray | None = None
    stamp_ns: int = 0
    known_centre: np.ndarray | None = None    # the camera's centre in a world frame (m), e.g. from /tf


@dataclass(frozen=True)
class SfmConfig:
    matching: str = "auto"               # auto | sequential | exhaustive
    exhaustive_up_to: int = 40           # auto: exhaustive for at most this many images
    sequential_overlap: int = 8          # neighbours matched per image in sequential mode
    max_image_size: int = 1600           # SIFT on images downscaled to this longest side
    max_features: int = 8192
    refine_intrinsics: bool = False      # calibrated cameras: hold K fixed
    min_registered_fraction: float = 0.5  # fewer registered images: the reconstruction fails
    threads: int = -1
    seed: int = 0
    verbose: bool = False                # COLMAP's per-step log (glog INFO) on stderr

    def __post_init__(self):
        if self.matching not in ("auto", "sequential", "exhaustive"):
            raise ValueError(f"matching={self.matching!r}: auto, sequential or exhaustive")
        if self.threads == 0 or self.threads < -1:
            raise ValueError(f"threads={self.threads}: -1 (every core) or a positive count")


@dataclass
class SfmResult:
    """Poses world(SfM)-to-camera per registered image name: rotation (3, 3), translation (3,).
    Sparse points xyz (P, 3), rgb (P, 3) uint8, track lengths (P,)."""

    ok: bool
    message: str
    images: int
    registered: list[str] = field(default_factory=list)
    unregistered: list[str] = field(default_factory=list)
    rotations: dict[str, np.ndarray] = field(default_factory=dict)
    translations: dict[str, np.ndarray] = field(default_factory=dict)
    intrinsics: dict[str, np.ndarray] = field(default_factory=dict)
    sparse_xyz: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    sparse_rgb: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.uint8))
    sparse_track: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    reprojection_error_px: float = float("nan")
    matching: str = ""
    workspace: Path | None = None        # with a workdir: images/ and model/ (the kept model) for COLMAP's MVS

    def centre(self, name: str) -> np.ndarray:
        return -self.rotations[name].T @ self.translations[name]

    def projection(self, name: str) -> np.ndarray:
        return self.intrinsics[name] @ np.hstack([self.rotations[name], self.translations[name][:, None]])


def undistort_view(view: SfmView) -> SfmView:
    """A pinhole view: distorted images are remapped to the same K (OpenCV)."""
    if view.distortion.size == 0 or not np.any(view.distortion):
        return view
    h, w = view.rgb.shape[:2]
    map1, map2 = cv2.initUndistortRectifyMap(view.k, view.distortion, None, view.k, (w, h), cv2.CV_32FC1)
    rgb = cv2.remap(view.rgb, map1, map2, cv2.INTER_LINEAR)
    mask = None
    if view.mask is not None:
        mask = cv2.remap(view.mask.astype(np.uint8), map1, map2, cv2.INTER_NEAREST) > 0
    return SfmView(view.name, rgb, view.k, np.zeros(0), mask, view.stamp_ns)


def run_sfm(views: list[SfmView], config: SfmConfig = SfmConfig(), workdir: Path | None = None) -> SfmResult:
    """Register the views; the largest model is kept. Never raises on bad imagery: `ok` false
    and `message` says what failed (too few images, no model, too few registered)."""
    import pycolmap

    pycolmap.logging.minloglevel = 0 if config.verbose else 1
    names = [v.name for v in views]
    if len(set(names)) != len(names):
        raise ValueError("view names must be unique")
    if len(views) < 3:
        return SfmResult(False, f"{len(views)} images: at least 3 are needed", len(views), unregistered=names)
    with tempfile.TemporaryDirectory(prefix="agg_sfm_") as scratch:
        root = Path(workdir) if workdir is not None else Path(scratch)
        image_dir, mask_dir = root / "images", root / "masks"
        image_dir.mkdir(parents=True, exist_ok=True)
        mask_dir.mkdir(parents=True, exist_ok=True)
        database = root / "database.db"
        database.unlink(missing_ok=True)
        pinhole = [undistort_view(v) for v in views]
        for view in pinhole:
            cv2.imwrite(str(image_dir / f"{view.name}.png"), cv2.cvtColor(view.rgb, cv2.COLOR_RGB2BGR))
            if view.mask is not None:
                # COLMAP reads <image name>.png from mask_path; zero pixels give no features
                cv2.imwrite(str(mask_dir / f"{view.name}.png.png"), view.mask.astype(np.uint8) * 255)
        shared_k = all(np.allclose(v.k, pinhole[0].k) and v.rgb.shape == pinhole[0].rgb.shape for v in pinhole)
        k = pinhole[0].k
        reader = pycolmap.ImageReaderOptions()
        reader.camera_model = "PINHOLE"
        reader.camera_params = f"{k[0, 0]},{k[1, 1]},{k[0, 2]},{k[1, 2]}"
        if any(v.mask is not None for v in pinhole):
            reader.mask_path = str(mask_dir)
        extraction = pycolmap.FeatureExtractionOptions()
        extraction.max_image_size = config.max_image_size
        extraction.num_threads = config.threads
        extraction.sift.max_num_features = config.max_features
        image_names = [f"{v.name}.png" for v in pinhole]
        if shared_k:
            pycolmap.extract_features(database, image_dir, image_names=image_names, camera_mode=pycolmap.CameraMode.SINGLE,
                                      reader_options=reader, extraction_options=extraction, device=pycolmap.Device.cpu)
        else:   # one camera per image, each with its own K
            for view, name in zip(pinhole, image_names):
                reader.camera_params = f"{view.k[0, 0]},{view.k[1, 1]},{view.k[0, 2]},{view.k[1, 2]}"
                pycolmap.extract_features(database, image_dir, image_names=[name], camera_mode=pycolmap.CameraMode.PER_IMAGE,
                                          reader_options=reader, extraction_options=extraction, device=pycolmap.Device.cpu)
        matching = config.matching
        if matching == "auto":
            matching = "exhaustive" if len(views) <= config.exhaustive_up_to else "sequential"
        match_options = pycolmap.FeatureMatchingOptions()
        match_options.num_threads = config.threads
        if matching == "exhaustive":
            pycolmap.match_exhaustive(database, matching_options=match_options, device=pycolmap.Device.cpu)
        else:
            pairing = pycolmap.SequentialPairingOptions()
            pairing.overlap = config.sequential_overlap
            pairing.quadratic_overlap = True
            pycolmap.match_sequential(database, matching_options=match_options, pairing_options=pairing,
                                      device=pycolmap.Device.cpu)
        options = pycolmap.IncrementalPipelineOptions()
        options.ba_refine_focal_length = config.refine_intrinsics
        options.ba_refine_principal_point = False
        options.ba_refine_extra_params = False
        options.num_threads = config.threads
        options.random_seed = config.seed
        options.multiple_models = False
        models = pycolmap.incremental_mapping(database, image_dir, root / "sparse", options=options)
    if not models:
        return SfmResult(False, "no initial image pair could be reconstructed (no overlap, too little texture "
                                "or degenerate motion)", len(views), unregistered=names, matching=matching)
    model = max(models.values(), key=lambda m: m.num_reg_images())
    result = SfmResult(True, "", len(views), matching=matching)
    if workdir is not None:
        (root / "model").mkdir(exist_ok=True)
        model.write(root / "model")
        result.workspace = root
    for image in model.images.values():
        if not image.has_pose:
            continue
        name = image.name[:-4]
        pose = image.cam_from_world()
        result.registered.append(name)
        result.rotations[name] = np.asarray(pose.rotation.matrix(), float)
        result.translations[name] = np.asarray(pose.translation, float)
        result.intrinsics[name] = np.asarray(image.camera.calibration_matrix(), float)
    order = {name: i for i, name in enumerate(names)}
    result.registered.sort(key=order.__getitem__)
    result.unregistered = [n for n in names if n not in result.rotations]
    points = list(model.points3D.values())
    if points:
        result.sparse_xyz = np.array([p.xyz for p in points], float)
        result.sparse_rgb = np.array([p.color for p in points], np.uint8)
        result.sparse_track = np.array([p.track.length() for p in points], int)
    result.reprojection_error_px = float(model.compute_mean_reprojection_error())
    fraction = len(result.registered) / len(views)
    if fraction < config.min_registered_fraction:
        result.ok = False
        result.message = (f"only {len(result.registered)} of {len(views)} images registered "
                          f"(< {config.min_registered_fraction:.0%}): too little overlap or texture")
    return result
