"""three_view: volume and mass of single rocks from a three-camera rig (seed ch. 4).

Subscribes [<camera_prefix>/]<view>/image_raw and .../camera_info for each view (run it in
the rig's namespace: /conveyor/{top,front,side}/image_raw for the conveyor rig), pairs the
three images by stamp within `tolerance_s`, and per triplet either takes it as the
calibration (the ball alone) or measures the rock:
agg_msgs/ParticleVolume on `particle_volume`, the three outlined views on `overlay`.
A triplet that cannot be measured (no ball, rock cut by the border, a view missing or too
late, a bad image) gets a diagnostic on /diagnostics naming the view and the reason, never
a made-up volume; the node goes on with the next triplet.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass

import cv2
import numpy as np
from agg_core.errors import UsageError
from agg_core.rig import CONVEYOR_BALL_DIAMETER_M
from agg_core.sync import StampPairer
from agg_ros.agg_convert import morphology2d_to_msg, morphology3d_to_msg
from agg_ros.convert import (
    DEFAULT_MAX_ASPECT_RATIO,
    DEFAULT_MAX_IMAGE_PIXELS,
    ConversionError,
    camera_info_to_intrinsics,
    image_to_rgb,
    numpy_to_image,
    stamp_to_ns,
)
from agg_ros.diagnostics import NodeDiagnostics
from agg_ros.node import GuardedNode, run_node
from agg_ros.params import declare_dataclass_parameters
from agg_ros.qos import RESULT_QOS
from agg_ros.worker import BoundedWorker, WorkItem
from agg_segment2d.core.colour import ColourSegmentationConfig
from sensor_msgs.msg import CameraInfo, Image

from agg_msgs.msg import ParticleVolume, VolumeCorrection
from agg_recon3d.core.three_view import SYSTEMATIC_CORRECTION, BallCalibration, ThreeViewConfig, ThreeViewError
from agg_recon3d.core.three_view_rig import ThreeViewRig, triplet_overlay


@dataclass(frozen=True)
class ThreeViewParameters:
    camera_prefix: str = ""                 # run the node in the rig's namespace (e.g. /conveyor)
    view_axes: tuple[str, ...] = ("top:+x,-y", "front:+x,-z", "side:+y,-z")
    ball_diameter_m: float = CONVEYOR_BALL_DIAMETER_M
    specific_gravity: float = 2.65
    systematic_correction: float = SYSTEMATIC_CORRECTION
    resolution_correction: bool = True
    voxels_long_side: int = 160
    threshold: str = "midpoint"
    tolerance_s: float = 0.05
    timeout_s: float = 1.0
    max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS
    max_aspect_ratio: float = DEFAULT_MAX_ASPECT_RATIO
    overlay_height_px: int = 360
    sensor_qos: str = "auto"
    frame_id: str = "belt"
    queue_depth: int = 2
    drop_policy: str = "oldest"
    calibration_file: str = ""


_DESCRIPTIONS = {
    "camera_prefix": "topics are <prefix>/<view>/image_raw and .../camera_info",
    "view_axes": "per view 'name:u,v': the rig axes (+x, -y, ...) along the image's right and down directions",
    "ball_diameter_m": "calibration ball diameter (m); the seed's field ball is 1.5 in. = 0.0381 m",
    "specific_gravity": "Gs for the mass estimate (mass = volume x Gs x 1000 kg/m^3)",
    "systematic_correction": "c1, the empirical factor for the three-view hull's overestimation (seed: 0.954)",
    "resolution_correction": "apply the seed's resolution correction c2(t, r_ball)",
    "voxels_long_side": "voxels along the rock's longest dimension",
    "threshold": "colour threshold: midpoint (between the representative colours), adaptive, otsu, hysteresis",
    "tolerance_s": "images of one triplet are stamped within this of each other",
    "timeout_s": "a triplet still incomplete this long (stamps or wall clock) is diagnosed",
    "max_image_pixels": "larger images are refused with a diagnostic",
    "max_aspect_ratio": "images longer than this times their width (or wider) are refused with a diagnostic",
    "overlay_height_px": "height of each view in the overlay image",
    "sensor_qos": "sensor inputs: auto (reliable, switched to best effort when a publisher offers only that, as "
                  "most drivers do), reliable or best_effort",
    "frame_id": "frame of the reconstruction (the rig's frame)",
    "queue_depth": "complete triplets waiting to be measured; beyond it one is dropped (counted, diagnosed)",
    "drop_policy": "which triplet a full queue drops: oldest (keep up with the belt) or newest",
    "calibration_file": "keep the ball calibration here (.npz): a restarted node measures on at once",
}


def _parse_view_axes(entries) -> dict[str, tuple[str, str]]:
    axes = {}
    for entry in entries:
        name, _, spec = str(entry).partition(":")
        parts = [p.strip() for p in spec.split(",")]
        if not name or len(parts) != 2:
            raise UsageError(f"parameter view_axes entry {entry!r}: expected 'view:u,v', e.g. 'top:+x,-y'")
        axes[name.strip()] = (parts[0], parts[1])
    if len(axes) != 3:
        raise UsageError(f"parameter view_axes: expected three views, got {list(axes)}")
    return axes


class ThreeViewNode(GuardedNode):
    def __init__(self) -> None:
        super().__init__("three_view")
        p = declare_dataclass_parameters(self, ThreeViewParameters, _DESCRIPTIONS)
        view_axes = _parse_view_axes(p.view_axes)
        for name, value in (("ball_diameter_m", p.ball_diameter_m), ("specific_gravity", p.specific_gravity),
                            ("systematic_correction", p.systematic_correction), ("tolerance_s", p.tolerance_s + 1e-12),
                            ("timeout_s", p.timeout_s)):
            if not value > 0:
                raise UsageError(f"parameter {name}={value}: must be positive")
        if p.threshold not in ("midpoint", "adaptive", "otsu", "hysteresis"):
            raise UsageError(f"parameter threshold={p.threshold!r}: choose midpoint, adaptive, otsu or hysteresis")
        config = ThreeViewConfig(ball_diameter_m=p.ball_diameter_m, specific_gravity=p.specific_gravity,
                                 systematic_correction=p.systematic_correction,
                                 resolution_correction=p.resolution_correction,
                                 voxels_long_side=p.voxels_long_side, view_axes=view_axes)
        try:
            from agg_recon3d.core.three_view import design_matrix

            design_matrix(view_axes)
        except ThreeViewError as error:
            raise UsageError(f"parameter view_axes: {error}") from None
        self.parameters = p
        self.rig = ThreeViewRig(config=config, segmentation=ColourSegmentationConfig(threshold=p.threshold))
        self.pairer = StampPairer(list(view_axes), int(p.tolerance_s * 1e9), int(p.timeout_s * 1e9))
        self.camera_info: dict[str, CameraInfo] = {}
        self.diagnostics = NodeDiagnostics(self)
        self.particles = 0
        self.last_frame_wall = time.monotonic()
        if p.calibration_file and os.path.isfile(p.calibration_file):
            try:
                self.rig.calibration = BallCalibration.load(p.calibration_file)
                self.get_logger().info(f"calibration restored from {p.calibration_file}")
            except (OSError, ValueError, KeyError) as error:
                self.diagnostics.diagnose("calibration_file", f"{p.calibration_file} unreadable ({error}); "
                                          "waiting for a calibration triplet", inputs=0)
        # measuring takes longer than a frame period on a slow machine: callbacks only pair
        # frames; one worker measures complete triplets behind a bounded queue
        self.worker = BoundedWorker("three_view_worker", self._measure, self.diagnostics, depth=p.queue_depth,
                                    policy=p.drop_policy, what="triplet", why_slow="measuring is slower than the rig")

        # outputs first: whoever sees our subscriptions (a player) finds the outputs announced
        self.volume_publisher = self.create_publisher(ParticleVolume, "particle_volume", RESULT_QOS)
        self.overlay_publisher = self.create_publisher(Image, "overlay", RESULT_QOS)
        prefix = p.camera_prefix.rstrip("/")
        for view in view_axes:
            base = f"{prefix}/{view}" if prefix else view
            self.create_sensor_subscription(Image, f"{base}/image_raw", lambda m, v=view: self.on_image(v, m),
                                            mode=p.sensor_qos)
            self.create_sensor_subscription(CameraInfo, f"{base}/camera_info",
                                            lambda m, v=view: self.on_camera_info(v, m), mode=p.sensor_qos)
        self.create_timer(min(0.5, p.timeout_s / 2), self.expire_stale)
        topics = f"{self.get_namespace().rstrip('/')}{'/' + prefix if prefix else ''}/{{{','.join(view_axes)}}}/image_raw"
        self.get_logger().info(f"three-view rig on {topics}, "
                               f"ball {p.ball_diameter_m * 1000:.1f} mm, c1 {p.systematic_correction}, Gs {p.specific_gravity}")

    # --- inputs -------------------------------------------------------------------------
    def on_camera_info(self, view: str, message: CameraInfo) -> None:
        try:
            camera_info_to_intrinsics(message)
        except ConversionError as error:
            self.diagnostics.diagnose(f"{view}/camera_info", f"ignored: {error}", inputs=0)
            return
        self.camera_info[view] = message

    def _rgb(self, view: str, message: Image) -> np.ndarray:
        rgb = image_to_rgb(message, max_pixels=self.parameters.max_image_pixels, accept_mono=False,
                           why_colour="colour segmentation needs colour",
                           max_aspect_ratio=self.parameters.max_aspect_ratio)
        info = self.camera_info.get(view)
        if info is not None:
            intrinsics = camera_info_to_intrinsics(info)
            if (intrinsics.width, intrinsics.height) == (rgb.shape[1], rgb.shape[0]) and np.any(intrinsics.distortion):
                rgb = cv2.undistort(rgb, intrinsics.k, intrinsics.distortion)
        return rgb

    def on_image(self, view: str, message: Image) -> None:
        self.diagnostics.count("received")
        self.last_frame_wall = time.monotonic()
        stamp = stamp_to_ns(message.header.stamp)
        try:
            rgb = self._rgb(view, message)
        except ConversionError as error:
            self.diagnostics.diagnose(f"{view}/image_raw", f"image at {stamp} ns refused: {error}", stamp_ns=stamp)
            return
        self.diagnostics.inspect(f"{view}/image_raw", message, stamps=False)   # the pairer judges stamps
        self._handle(self.pairer.add(view, stamp, (rgb, message.header)))

    def expire_stale(self) -> None:
        if self.pairer.open and time.monotonic() - self.last_frame_wall > self.parameters.timeout_s:
            self._handle(self.pairer.flush())

    # --- triplets -----------------------------------------------------------------------
    def _handle(self, events) -> None:
        for stream, stamp, _ in events.late:
            self.diagnostics.diagnose(f"{stream}/image_raw", f"image at {stamp} ns is late: not newer than a "
                                      "triplet already measured or diagnosed (out of order or a duplicate)", stamp_ns=stamp)
        for stream, stamp, _ in events.duplicate:
            self.diagnostics.diagnose(f"{stream}/image_raw", f"second image for the triplet at {stamp} ns ignored",
                                      stamp_ns=stamp)
        for group in events.expired:
            missing = group.missing(self.pairer.streams)
            self.diagnostics.diagnose(f"{missing[0]}/image_raw", f"view {', '.join(missing)} missing or too late for the "
                                      f"triplet at {group.stamp_ns} ns; {len(group.frames)} image(s) not measured",
                                      stamp_ns=group.stamp_ns, inputs=len(group.frames))
        for group in events.complete:
            self._enqueue(group)

    def _enqueue(self, group) -> None:
        self.worker.submit(WorkItem(group, group.stamp_ns, len(group.frames)))

    def destroy_node(self) -> None:
        self.worker.stop()
        super().destroy_node()

    def _measure(self, item: WorkItem) -> None:
        group = item.payload
        images = {view: group.frames[view][1][0] for view in self.pairer.streams}
        header = group.frames[self.pairer.streams[0]][1][1]
        try:
            outcome = self.rig.analyse(images)
        except ThreeViewError as error:
            self.diagnostics.diagnose(f"{error.view or 'triplet'}/image_raw", f"triplet at {group.stamp_ns} ns not "
                                      f"measured: {error.reason}", stamp_ns=group.stamp_ns, inputs=len(images))
            return
        self.diagnostics.count("answered", len(images))
        overlay = triplet_overlay(images, outcome, height_px=self.parameters.overlay_height_px)
        overlay_header = type(header)(stamp=header.stamp, frame_id=header.frame_id)
        self.overlay_publisher.publish(numpy_to_image(overlay, "rgb8", overlay_header))
        if outcome.kind == "calibration":
            if self.parameters.calibration_file:
                self.rig.calibration.save(self.parameters.calibration_file)
            diameters = ", ".join(f"{v} {outcome.ball_masks[v].sum() ** 0.5 * 2 / np.pi ** 0.5:.1f} px" for v in images)
            self.get_logger().info(f"calibrated from the ball alone at {group.stamp_ns} ns: {diameters}")
            return
        self.particles += 1
        self.volume_publisher.publish(self._message(outcome.result, header))
        result = outcome.result
        self.get_logger().info(f"rock {self.particles} at {group.stamp_ns} ns: volume {result.volume_m3 * 1e6:.1f} cm^3 "
                               f"(raw {result.raw_volume_m3 * 1e6:.1f}), mass {result.mass_kg:.3f} kg")

    def _message(self, result, header) -> ParticleVolume:
        message = ParticleVolume()
        message.header.stamp = header.stamp
        message.header.frame_id = self.parameters.frame_id
        message.id = self.particles
        message.view_names = list(result.views)
        message.view_scale_m_per_px = [float(result.scale_m_per_px[v]) for v in result.views]
        message.ball_diameter_px = [float(result.ball_diameter_px[v]) for v in result.views]
        message.calibration_source = result.calibration_source
        message.view_morphology = [morphology2d_to_msg(result.view_morphology[v]) for v in result.views]
        message.dimensions_m = [float(v) for v in result.dimensions_m]
        message.orthogonality_residual_m = float(result.orthogonality_residual_m)
        message.voxel_size_m = float(result.voxel_size_m)
        message.raw_volume_m3 = float(result.raw_volume_m3)
        message.corrections = [VolumeCorrection(name=c.name, factor=float(c.factor), detail=c.detail)
                               for c in result.corrections]
        message.volume_m3 = float(result.volume_m3)
        message.morphology = morphology3d_to_msg(result.morphology)
        message.density_kg_m3 = float(result.density_kg_m3)
        message.estimated_mass_kg = float(result.mass_kg)
        message.midway_dimensions_m = [float(v) for v in result.midway_dimensions_m]
        message.cuboid_volume_m3 = float(result.cuboid_volume_m3)
        return message


def main(args=None) -> int:
    return run_node(ThreeViewNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
