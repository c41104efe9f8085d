"""multiview_reconstruction: a metric point cloud of a stockpile (or particle) from an image
stream, UAV or walk-around (seed ch. 6 and 10).

Subscribes <camera>/image_raw (rgb8, bgr8, rgba8, bgra8, mono8) or, with `compressed`,
<camera>/image_raw/compressed (jpeg/png), and <camera>/camera_info (intrinsics, distortion);
with `use_masks`, <camera>/mask (mono8, non-zero = foreground) matched to images by stamp.
Keeps sharp keyframes that moved enough, and reconstructs a batch when triggered: the
service ~/reconstruct (std_srvs/Trigger), `reconstruct_after_images` keyframes, or the end of
the stream (`reconstruct_after_idle_s` without images). It keeps accepting images while it
reconstructs (they form the next batch). Publishes
  cloud          sensor_msgs/PointCloud2 (x, y, z m, rgb) in `frame_id`: the marker ground
                 frame (origin under the blue marker, x to red, z up), with the ball
                 the SfM frame in metres, or with scale_reference poses `pose_frame`
                 (the reconstruction aligned to the camera poses on /tf: a UAV's GNSS/INS
                 publishes each image's camera pose, as the simulated orbit does)
  camera_poses   geometry_msgs/PoseArray: camera-to-frame poses (optical axes) of the
                 registered keyframes
  report         agg_msgs/ReconstructionReport: registered images, reprojection error,
                 scale and its residual, points; ok false with the reason when it failed
No cloud is published at a made-up scale: without markers (or ball) found, the report
says so, unless scale_reference is "none" (then frame "sfm_unscaled" and frame_id
`<frame_id>_unscaled`).
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass, replace

import numpy as np
from agg_core.errors import UsageError
from agg_core.frames import TransformError
from agg_ros.convert import (
    DEFAULT_MAX_ASPECT_RATIO,
    DEFAULT_MAX_IMAGE_PIXELS,
    ConversionError,
    camera_info_to_intrinsics,
    compressed_image_to_rgb,
    image_to_numpy,
    image_to_rgb,
    make_header,
    pack_rgb,
    stamp_to_ns,
    xyz_to_pointcloud2,
)
from agg_ros.diagnostics import NodeDiagnostics
from agg_ros.node import GuardedNode, run_node
from agg_ros.params import declare_dataclass_parameters
from agg_ros.qos import RESULT_QOS
from agg_ros.tf import TransformListener
from agg_ros.worker import BoundedWorker, WorkItem
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Pose, PoseArray
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, PointCloud2
from std_srvs.srv import Trigger

from agg_msgs.msg import ReconstructionReport
from agg_recon3d.core.keyframes import KeyframeConfig, KeyframeSelector
from agg_recon3d.core.reconstruction import SCALE_REFERENCES, Reconstruction, ReconstructionParameters, reconstruct
from agg_recon3d.core.sfm import SfmView


@dataclass(frozen=True)
class MultiviewParameters(ReconstructionParameters):
    """The reconstruction's settings (agg_recon3d.core) and the node's own: topics, batching,
    keyframes, limits."""
    camera: str = "uav/camera"
    compressed: bool = False
    use_masks: bool = False
    frame_id: str = "marker_ground"
    pose_frame: str = "map"
    reconstruct_after_images: int = 0
    reconstruct_after_idle_s: float = 3.0
    min_sharpness_ratio: float = 0.5
    min_motion: float = 0.02
    max_keyframes: int = 100
    max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS
    max_aspect_ratio: float = DEFAULT_MAX_ASPECT_RATIO
    sensor_qos: str = "auto"


_DESCRIPTIONS = {
    "camera": "topics are <camera>/image_raw (or .../compressed), <camera>/camera_info, <camera>/mask",
    "compressed": "subscribe <camera>/image_raw/compressed (sensor_msgs/CompressedImage) instead of image_raw",
    "use_masks": "use <camera>/mask (mono8, same stamp; zero = background gives no features and no points)",
    "frame_id": "frame of the published cloud and poses",
    "pose_frame": "scale_reference poses: each image's camera pose is looked up on /tf (image frame_id at its stamp) "
                  "in this frame, the reconstruction is aligned to those centres and published in this frame",
    "scale_reference": f"metric scale from: {', '.join(SCALE_REFERENCES)} (none: cloud in SfM units, frame <frame_id>_unscaled)",
    "marker_layout": "markers: field (three crossed blocks, red/blue/yellow) or turntable (red, green, blue, yellow "
                     "labels at the corners of a square, in that order around it)",
    "blue_red_m": "measured distance between the blue and red marker crosses (m)",
    "blue_yellow_m": "measured distance between the blue and yellow marker crosses (m)",
    "marker_height_m": "height of the marker crosses above the ground (block edge, m)",
    "turntable_side_m": "turntable layout: measured side of the labels' square (m)",
    "ball_diameter_m": "scale_reference ball: its diameter (m); the seed's ball is 2.25 in.",
    "reconstruct_after_images": "reconstruct when this many keyframes are buffered (0: off)",
    "reconstruct_after_idle_s": "reconstruct when no image came for this long: the end of the stream (0: off)",
    "matching": "SfM matching: auto (exhaustive up to 40 images, else sequential), sequential, exhaustive",
    "max_image_size": "SIFT runs on images downscaled to this longest side (px)",
    "sfm_threads": "SfM threads (-1: every core; 1: the same poses on every run, about 1.6x slower SfM; "
                   "multi-threaded matching and bundle adjustment differ slightly from run to run)",
    "dense_method": "dense stereo: auto (COLMAP patch-match when pycolmap has CUDA, else CPU SGBM + fusion), cpu, colmap",
    "dense_scale": "CPU dense stereo: image scale (1: full resolution, slower)",
    "dense_min_consistent_views": "CPU dense stereo: other views whose depth must agree before a point is kept",
    "dense_depth_tolerance": "CPU dense stereo: relative depth agreement between views (0.005: 5 mm at 1 m)",
    "dense_average": "CPU dense stereo: each kept point is the mean of the agreeing views' points (one surface "
                     "layer: more accurate, less complete)",
    "dense_max_free_space_violations": "CPU dense stereo: drop a fused point more than this many other views see "
                                       "past (it lies in their free space: a rock fattened over the ground beside "
                                       "it); -1: never",
    "dense_free_space_support_ratio": "CPU dense stereo: with dense_max_free_space_violations, this fraction of a "
                                      "point's agreeing views may also see past it (0: the strict count)",
    "dense_max_disparities": "CPU dense stereo: the widest disparity search of a pair (px at dense_scale, a multiple "
                             "of 16); a pair needing more is counted in a diagnostic note",
    "voxel_m": "fused points merged per voxel of this edge (m)",
    "remove_ground": "remove the ground plane (RANSAC) from the cloud",
    "ground_height_m": "with remove_ground: points up to this above the plane are ground (m)",
    "density_per_m2": "thin the cloud to this surface density for segmentation (0: keep; seed ~25000)",
    "crop_radius_m": "keep points within this horizontal distance of the pile centre (marker frame: the median of "
                     "what stands 3 cm above the ground; else the origin; 0: all)",
    "min_sharpness_ratio": "keyframes: drop images blurrier than this fraction of the median sharpness",
    "min_motion": "keyframes: drop images that moved less than this fraction of the width since the last",
    "max_keyframes": "keyframes per batch at most (later images are diagnosed and dropped)",
    "max_image_pixels": "larger images are refused with a diagnostic",
    "max_aspect_ratio": "images longer than this times their width (or wider) are refused with a diagnostic",
    "sensor_qos": "sensor inputs: auto (reliable, switched to best effort when a publisher offers only that, as "
                  "most drivers do), reliable or best_effort",
}


WAITING_FOR_CAMERA_INFO = 10     # images held until the first camera_info arrives


@dataclass
class _Batch:
    views: list[SfmView]
    received: int
    skipped: int
    last_stamp_ns: int


class MultiviewReconstructionNode(GuardedNode):
    def __init__(self) -> None:
        super().__init__("multiview_reconstruction")
        p = declare_dataclass_parameters(self, MultiviewParameters, _DESCRIPTIONS)
        if p.scale_reference not in SCALE_REFERENCES:
            raise UsageError(f"parameter scale_reference={p.scale_reference!r}: choose {', '.join(SCALE_REFERENCES)}")
        for name in ("blue_red_m", "blue_yellow_m", "turntable_side_m", "ball_diameter_m", "voxel_m", "max_image_size"):
            if not getattr(p, name) > 0:
                raise UsageError(f"parameter {name}={getattr(p, name)}: must be positive")
        if p.reconstruct_after_images < 0 or p.reconstruct_after_idle_s < 0:
            raise UsageError("parameters reconstruct_after_images and reconstruct_after_idle_s must not be negative")
        self.parameters = p
        try:
            self.config = p.config()
        except ValueError as error:
            raise UsageError(f"parameters: {error}") from error
        self.keyframe_config = KeyframeConfig(p.min_sharpness_ratio, p.min_motion, p.max_keyframes)
        self.lock = threading.Lock()
        self._new_batch()
        self.last_image_time = 0.0
        self.camera_info: CameraInfo | None = None
        self.waiting: list[tuple[int, np.ndarray]] = []
        self.masks: dict[int, np.ndarray] = {}
        self.image_frames: dict[int, str] = {}        # stamp -> the image's frame_id (for its pose on /tf)
        self.diagnostics = NodeDiagnostics(self)
        self.tf = None
        if p.scale_reference == "poses":
            if not p.pose_frame:
                raise UsageError("parameter pose_frame: scale_reference poses needs the frame of the camera poses")
            # the poses of a whole flight are looked up after it (tf2 keeps 10 s): an hour of them
            self.tf = TransformListener(self, diagnostics=self.diagnostics, cache_s=3600.0)
        self.worker = BoundedWorker("multiview_worker", self._reconstruct, self.diagnostics, depth=1, policy="oldest",
                                    what="reconstruction", why_slow="a reconstruction is still running")
        base = p.camera.rstrip("/")
        self.cloud_publisher = self.create_publisher(PointCloud2, "cloud", RESULT_QOS)
        self.poses_publisher = self.create_publisher(PoseArray, "camera_poses", RESULT_QOS)
        self.report_publisher = self.create_publisher(ReconstructionReport, "report", RESULT_QOS)
        self.create_service(Trigger, "~/reconstruct", self.on_trigger)
        if p.reconstruct_after_idle_s > 0:
            self.create_timer(min(0.5, p.reconstruct_after_idle_s / 2), self.on_timer)
        # inputs last: whoever sees our subscriptions (a player) finds the outputs announced
        sensor = {"mode": p.sensor_qos, "depth": 50}      # an orbit's photos come in bursts
        self.create_sensor_subscription(CameraInfo, f"{base}/camera_info", self.on_camera_info, **sensor)
        if p.use_masks:
            self.create_sensor_subscription(Image, f"{base}/mask", self.on_mask, **sensor)
        if p.compressed:
            self.create_sensor_subscription(CompressedImage, f"{base}/image_raw/compressed", self.on_compressed, **sensor)
        else:
            self.create_sensor_subscription(Image, f"{base}/image_raw", self.on_image, **sensor)
        self.get_logger().info(f"multi-view reconstruction of {base}/image_raw{'/compressed' if p.compressed else ''}: "
                               f"scale from {p.scale_reference}, frame {p.frame_id}, reconstruct after "
                               f"{p.reconstruct_after_images or '-'} keyframes / {p.reconstruct_after_idle_s or '-'} s idle "
                               "/ on ~/reconstruct")

    def _new_batch(self) -> None:
        self.views: list[SfmView] = []
        self.selector = KeyframeSelector(self.keyframe_config)
        self.received = 0
        self.skipped = 0

    # inputs -------------------------------------------------------------------------------
    def on_camera_info(self, message: CameraInfo) -> None:
        try:
            camera_info_to_intrinsics(message)
        except ConversionError as error:
            self.diagnostics.diagnose("camera_info", f"ignored: {error}", inputs=0)
            return
        with self.lock:
            self.camera_info = message
            waiting, self.waiting = self.waiting, []
        for stamp, rgb in waiting:
            self._add_keyframe(stamp, rgb)

    def on_mask(self, message: Image) -> None:
        try:
            mask = image_to_numpy(message, max_pixels=self.parameters.max_image_pixels)
        except ConversionError as error:
            self.diagnostics.diagnose("mask", f"mask at {stamp_to_ns(message.header.stamp)} ns ignored: {error}", inputs=0)
            return
        if mask.ndim != 2:
            self.diagnostics.diagnose("mask", f"mask encoding {message.encoding!r} ignored: need mono8", inputs=0)
            return
        with self.lock:
            self.masks[stamp_to_ns(message.header.stamp)] = mask > 0
            while len(self.masks) > 4 * self.parameters.max_keyframes:
                self.masks.pop(next(iter(self.masks)))

    def on_image(self, message: Image) -> None:
        p = self.parameters
        self._accept(message, lambda: image_to_rgb(message, max_pixels=p.max_image_pixels,
                                                   max_aspect_ratio=p.max_aspect_ratio))

    def on_compressed(self, message: CompressedImage) -> None:
        p = self.parameters
        self._accept(message, lambda: compressed_image_to_rgb(message, max_pixels=p.max_image_pixels,
                                                              max_aspect_ratio=p.max_aspect_ratio))

    def _accept(self, message, decode) -> None:
        self.diagnostics.count("received")
        header = message.header
        stamp = stamp_to_ns(header.stamp)
        self.last_image_time = time.monotonic()
        try:
            rgb = decode()
        except ConversionError as error:
            self.diagnostics.diagnose("image_raw", f"image at {stamp} ns refused: {error}", stamp_ns=stamp)
            return
        self.diagnostics.inspect("image_raw", message)
        with self.lock:
            self.image_frames[stamp] = header.frame_id
            while len(self.image_frames) > 4 * self.parameters.max_keyframes:
                self.image_frames.pop(next(iter(self.image_frames)))
            if self.camera_info is None:          # the stream's first images may precede camera_info
                if len(self.waiting) < WAITING_FOR_CAMERA_INFO:
                    self.waiting.append((stamp, rgb))
                    return
                self.diagnostics.diagnose("image_raw", f"image at {stamp} ns refused: no camera_info received yet "
                                          f"(SfM needs the intrinsics; {len(self.waiting)} images wait)", stamp_ns=stamp)
                return
        self._add_keyframe(stamp, rgb)

    def _add_keyframe(self, stamp: int, rgb: np.ndarray) -> None:
        intrinsics = camera_info_to_intrinsics(self.camera_info)
        if (intrinsics.width, intrinsics.height) != (rgb.shape[1], rgb.shape[0]):
            self.diagnostics.diagnose("image_raw", f"image at {stamp} ns refused: {rgb.shape[1]}x{rgb.shape[0]} but "
                                      f"camera_info says {intrinsics.width}x{intrinsics.height}", stamp_ns=stamp)
            return
        with self.lock:
            self.received += 1
            if any(view.stamp_ns == stamp for view in self.views):
                self.diagnostics.diagnose("image_raw", f"image at {stamp} ns refused: a keyframe with this stamp is "
                                          "already buffered (duplicate stamp)", stamp_ns=stamp)
                return
            kept, why = self.selector.offer(rgb)
            if not kept:
                self.skipped += 1
                self.diagnostics.count("answered")          # a decision: not a keyframe
                self.get_logger().debug(f"image at {stamp} ns not a keyframe: {why}")
                return
            mask = self.masks.get(stamp) if self.parameters.use_masks else None
            if self.parameters.use_masks and mask is None:
                self.diagnostics.diagnose("mask", f"image at {stamp} ns has no mask with its stamp: used unmasked",
                                          inputs=0)
            self.views.append(SfmView(str(stamp), rgb, intrinsics.k, np.asarray(intrinsics.distortion, float),
                                      mask if mask is not None and mask.shape == rgb.shape[:2] else None, stamp))
            count = len(self.views)
        if self.parameters.reconstruct_after_images and count >= self.parameters.reconstruct_after_images:
            self._submit("keyframe count")

    # triggers -----------------------------------------------------------------------------
    def on_timer(self) -> None:
        idle = time.monotonic() - self.last_image_time
        if self.views and idle >= self.parameters.reconstruct_after_idle_s:
            self._submit(f"no image for {idle:.1f} s")

    def on_trigger(self, _request, response):
        started = self._submit("service call")
        response.success = started > 0
        response.message = (f"reconstructing {started} keyframes" if started
                            else "no keyframes buffered since the last reconstruction")
        return response

    def _submit(self, reason: str) -> int:
        with self.lock:
            if not self.views:
                return 0
            batch = _Batch(self.views, self.received, self.skipped, self.views[-1].stamp_ns)
            self._new_batch()
        self.get_logger().info(f"reconstructing {len(batch.views)} keyframes ({reason})")
        self.worker.submit(WorkItem(batch, batch.last_stamp_ns, inputs=len(batch.views)))
        return len(batch.views)

    def destroy_node(self) -> None:
        self.worker.stop()
        super().destroy_node()

    # work ---------------------------------------------------------------------------------
    def _with_known_centres(self, views: list[SfmView]) -> list[SfmView]:
        """Each keyframe's camera centre in pose_frame from /tf at its stamp (looked up now: the
        transforms of the whole flight have arrived); keyframes without one are noted."""
        located, missing = [], []
        for view in views:
            with self.lock:
                frame = self.image_frames.get(view.stamp_ns, "")
            try:
                matrix = self.tf.tree.lookup(self.parameters.pose_frame, frame, view.stamp_ns) if frame else None
            except TransformError as error:
                missing.append(str(error))
                matrix = None
            if matrix is None and not frame:
                missing.append(f"image at {view.stamp_ns} ns has no frame_id")
            located.append(replace(view, known_centre=matrix[:3, 3].copy()) if matrix is not None else view)
        if missing:
            self.diagnostics.note("camera poses", f"{len(missing)} of {len(views)} keyframes have no pose in "
                                                  f"{self.parameters.pose_frame!r} on /tf (first: {missing[0]}); aligned "
                                                  "on the others")
        return located

    def _reconstruct(self, item: WorkItem) -> None:
        batch: _Batch = item.payload
        started = time.perf_counter()
        views = self._with_known_centres(batch.views) if self.tf is not None else batch.views
        result = reconstruct(views, self.config)
        seconds = time.perf_counter() - started
        frame_id = self.parameters.frame_id if result.frame != "sfm_unscaled" else f"{self.parameters.frame_id}_unscaled"
        if result.frame == "poses":
            frame_id = self.parameters.pose_frame
        header = make_header(frame_id, batch.last_stamp_ns)
        self.report_publisher.publish(self._report(result, batch, header, seconds))
        clipped = int(result.report.get("stereo_pairs_range_clipped", 0))
        if clipped:
            self.diagnostics.note("dense stereo", f"{clipped} of {result.report.get('stereo_pairs', 0)} stereo pairs "
                                                  "needed a wider disparity search than the matcher's cap: their "
                                                  "nearest pixels are unmatched (lower dense_scale or raise "
                                                  "dense_max_disparities)")
        if result.ok:
            self.cloud_publisher.publish(xyz_to_pointcloud2(result.xyz.astype(np.float32), header,
                                                            rgb=pack_rgb(result.rgb)))
            self.poses_publisher.publish(self._poses(result, header))
            self.diagnostics.count("answered", len(batch.views))
            self.get_logger().info(f"{result.message}; scale residual {result.scale_residual:.2%}, {seconds:.0f} s")
        else:
            self.diagnostics.diagnose("reconstruction", f"{len(batch.views)} keyframes up to {batch.last_stamp_ns} ns: "
                                      f"{result.message}", level=DiagnosticStatus.ERROR, inputs=len(batch.views))

    @staticmethod
    def _poses(result: Reconstruction, header) -> PoseArray:
        poses = PoseArray(header=header)
        for name in result.sfm.registered:
            matrix = result.cameras[name]
            x, y, z, w = Rotation.from_matrix(matrix[:3, :3]).as_quat()
            pose = Pose()
            pose.position.x, pose.position.y, pose.position.z = (float(v) for v in matrix[:3, 3])
            pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in (x, y, z, w))
            poses.poses.append(pose)
        return poses

    def _report(self, result: Reconstruction, batch: _Batch, header, seconds: float) -> ReconstructionReport:
        report = result.report
        return ReconstructionReport(
            header=header, ok=result.ok, message=result.message, images=len(batch.views),
            registered=len(result.sfm.registered),
            registered_stamps_ns=[int(n) for n in result.sfm.registered],
            unregistered_stamps_ns=[int(n) for n in result.sfm.unregistered],
            reprojection_error_px=float(result.sfm.reprojection_error_px), matching=result.sfm.matching,
            scale_reference=self.parameters.scale_reference, frame=result.frame,
            scale_m_per_unit=float(result.scale), scale_residual=float(result.scale_residual),
            stereo_pairs=int(report.get("stereo_pairs", 0)), points=int(len(result.xyz)) if result.ok else 0,
            ground_points_removed=int(report.get("ground_points_removed", 0)), seconds=seconds,
            images_received=batch.received, images_skipped=batch.skipped)


def main(args=None) -> int:
    return run_node(MultiviewReconstructionNode, sys.argv if args is None else args)
