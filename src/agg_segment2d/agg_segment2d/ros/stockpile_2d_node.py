"""stockpile_2d: every rock in a stockpile photo, its size, shape, volume and weight, and the
gradation of the photos seen so far (seed ch. 5).

Subscribes <camera>/image_raw (rgb8, bgr8, rgba8, bgra8 or mono8) and <camera>/camera_info
(undistortion; with `distance_m`, a scale when the image holds no ball). Per image publishes
  instances         agg_msgs/Instance2DArray: masks, scores, 2D morphology, ellipsoid volume
                    and mass, the scale and where it came from
  labels            sensor_msgs/Image mono16: one instance id per pixel (0: none)
  overlay           sensor_msgs/Image rgb8: outlines (rocks, the ball) and the scale
  image_gradation   agg_msgs/GradationReport per metric for this image
  gradation         agg_msgs/GradationReport per metric accumulated over the run
(metrics: equivalent_diameter_m and flat_elongated_ratio by count, mass_kg by mass).
Services: ~/get_gradation (agg_msgs/GetGradation: the run's reports so far, any metric, any
bins, optionally starting a new sample) and ~/reset (std_srvs/Trigger: start a new sample).
An image without a ball and without a scale parameter is still segmented, with NaN sizes,
scale_source "none" and a diagnostic; it never gets an invented scale.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from agg_core.errors import UsageError
from agg_core.specs import find_spec
from agg_ros.agg_convert import gradation_to_msg, instances2d_to_msg
from agg_ros.convert import (
    DEFAULT_MAX_ASPECT_RATIO,
    DEFAULT_MAX_IMAGE_PIXELS,
    CameraIntrinsics,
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
from sensor_msgs.msg import CameraInfo, Image
from std_srvs.srv import Trigger

from agg_msgs.msg import GradationReport, Instance2DArray
from agg_msgs.srv import GetGradation
from agg_segment2d.core.stockpile_photo import BALL_DIAMETER_M, SPEC_MEASURES, PhotoConfig, PhotoRun
from agg_segment2d.models.registry import DEFAULT_MODEL, SEGMENTERS, make_segmenter


@dataclass(frozen=True)
class Stockpile2DParameters:
    camera: str = "camera"
    model: str = DEFAULT_MODEL
    weights: str = ""
    # each model's own options (agg_segment2d.models.registry: UNetOptions, MaskRCNNOptions);
    # unset: the weights' or the model's own setting
    score_threshold: float | None = None
    tile_px: int | None = None
    min_side_px: int | None = None
    shrink_side_px: int | None = None
    min_score: float | None = None
    grow_px: int | None = None
    convex_fill: bool | None = None
    boundary_weight: float | None = None
    merge_below_boundary: float | None = None
    smooth_px: float | None = None
    flip_average: bool = False
    runtime: str = "auto"
    ball_diameter_m: float = BALL_DIAMETER_M
    fer_3d: float = 2.0
    specific_gravity: float = 2.65
    scale_m_per_px: float = 0.0
    distance_m: float = 0.0
    exclude_border: bool = True
    sample_id: str = "run"
    spec: str = ""
    max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS
    max_aspect_ratio: float = DEFAULT_MAX_ASPECT_RATIO
    sensor_qos: str = "auto"
    queue_depth: int = 2
    drop_policy: str = "oldest"


_DESCRIPTIONS = {
    "camera": "topics are <camera>/image_raw and <camera>/camera_info",
    "model": f"segmenter: {', '.join(SEGMENTERS)}",
    "weights": "weights of the model: empty, the committed default; unet_synthetic or unet_synthetic_belt, the "
               "synthetic-only U-Nets (pile renders; then belt renders); "
               "or a file",
    "score_threshold": "maskrcnn: confidence kept (unset: the seed's 0.7)",
    "tile_px": "maskrcnn: images larger than this are segmented in overlapping tiles (unset: 768)",
    "min_side_px": "unet: images with a shorter side are enlarged to it for the network (unset: the weights' "
                   "setting: 450 for the committed default, 720 for unet_synthetic, 0 for unet_synthetic_belt; 0: never)",
    "shrink_side_px": "unet: images with a longer short side are shrunk to it for the network and labelled at "
                      "their own size (unset: the weights' setting, 1024 for the committed ones; 0: never)",
    "min_score": "unet: rocks with a lower score (mean foreground probability) are dropped (unset: the weights' "
                 "setting: 0.75 for the committed default, 0.8 for unet_synthetic, 0.65 for unet_synthetic_belt)",
    "grow_px": "unet: rocks are grown by this many photo pixels into the background after decoding (unset: the "
               "weights' setting: 0 for the committed ones; 0: as decoded)",
    "convex_fill": "unet: rocks are filled out to their convex hulls over the background around them after "
                   "decoding (unset: the weights' setting: on for the committed default, off for the synthetic-only "
                   "ones)",
    "boundary_weight": "unet: the split between touching rocks follows the distance minus this much of the "
                       "boundary probability (unset: the weights' setting: 0.5 for the committed default, 0 for the "
                       "synthetic-only ones)",
    "merge_below_boundary": "unet: touching rocks whose shared border has a lower mean boundary probability are "
                            "one rock (unset: the weights' setting: 0.15 for the committed default, 0 (never) for "
                            "the synthetic-only ones)",
    "smooth_px": "unet: rock outlines are smoothed by a Gaussian of this sigma (photo pixels) before the convex "
                 "fill (unset: the weights' setting: 1 for the committed default, 0 for the synthetic-only ones)",
    "flip_average": "unet: also segment the photo mirrored left to right and average the two passes (more "
                    "complete and precise, twice the network's time)",
    "runtime": "unet: how the network runs: auto (ONNX Runtime on a CPU when installed, else torch), torch or "
               "onnxruntime",
    "ball_diameter_m": "calibration ball diameter (m); the seed's stockpile ball is 2.25 in. = 0.05715 m",
    "fer_3d": "assumed 3D flat and elongated ratio c/a for the ellipsoid volume (seed: ~2 for riprap)",
    "specific_gravity": "Gs for the mass (mass = volume x Gs x 1000 kg/m^3)",
    "scale_m_per_px": "scale used when an image holds no ball (0: none; results flagged scale_source=parameter)",
    "distance_m": "camera-to-pile distance: with CameraInfo, a scale when there is no ball (flagged camera_distance)",
    "exclude_border": "leave rocks cut by the image border out of the gradations",
    "sample_id": "sample name in the run's gradation reports (after a reset: <sample_id>-2, -3, ...)",
    "spec": "a specification class (e.g. FP14-3, or FILE.yaml:CLASS) the run's gradation reports carry the verdict "
            "against (empty: none); photos give intermediate dimension (L min), longest dimension, ESD or mass",
    "max_image_pixels": "larger images are refused with a diagnostic",
    "max_aspect_ratio": "images longer than this times their width (or wider) are refused with a diagnostic",
    "sensor_qos": "sensor inputs: auto (reliable, switched to best effort when a publisher offers only that, as "
                  "most drivers do), reliable or best_effort",
    "queue_depth": "images waiting to be segmented; beyond it one is dropped (counted, diagnosed)",
    "drop_policy": "which image a full queue drops: oldest or newest",
}

class Stockpile2DNode(GuardedNode):
    def __init__(self) -> None:
        super().__init__("stockpile_2d")
        p = declare_dataclass_parameters(self, Stockpile2DParameters, _DESCRIPTIONS)
        self.parameters = p
        self.segmenter = make_segmenter(p.model, p.weights, score_threshold=p.score_threshold, tile_px=p.tile_px,
                                        min_side_px=p.min_side_px, shrink_side_px=p.shrink_side_px,
                                        min_score=p.min_score, grow_px=p.grow_px, convex_fill=p.convex_fill,
                                        boundary_weight=p.boundary_weight,
                                        merge_below_boundary=p.merge_below_boundary, smooth_px=p.smooth_px,
                                        flip_average=p.flip_average,
                                        runtime=p.runtime)
        try:
            self.config = PhotoConfig(ball_diameter_m=p.ball_diameter_m, fer_3d=p.fer_3d,
                                      specific_gravity=p.specific_gravity, exclude_border=p.exclude_border,
                                      scale_m_per_px=p.scale_m_per_px, distance_m=p.distance_m)
        except ValueError as error:
            raise UsageError(f"parameters: {error}") from None
        self.run = PhotoRun(self.segmenter, self.config)
        self.spec = find_spec(p.spec)[0] if p.spec else None
        if self.spec is not None and self.spec.measure not in SPEC_MEASURES:
            raise UsageError(f"parameter spec={p.spec!r}: its measure {self.spec.measure!r} is not one a photo gives "
                             f"({', '.join(SPEC_MEASURES)})")
        self.camera: CameraIntrinsics | None = None
        self.diagnostics = NodeDiagnostics(self)
        self.worker = BoundedWorker("stockpile_2d_worker", self._segment, self.diagnostics, depth=p.queue_depth,
                                    policy=p.drop_policy, what="image", why_slow="segmenting is slower than the camera")
        base = p.camera.rstrip("/")
        self.instances_publisher = self.create_publisher(Instance2DArray, "instances", RESULT_QOS)
        self.labels_publisher = self.create_publisher(Image, "labels", RESULT_QOS)
        self.overlay_publisher = self.create_publisher(Image, "overlay", RESULT_QOS)
        self.image_gradation_publisher = self.create_publisher(GradationReport, "image_gradation", RESULT_QOS)
        self.gradation_publisher = self.create_publisher(GradationReport, "gradation", RESULT_QOS)
        self.create_service(GetGradation, "~/get_gradation", self.on_get_gradation)
        self.create_service(Trigger, "~/reset", self.on_reset)
        # inputs last: whoever sees our subscriptions (a player) finds the outputs announced
        self.create_sensor_subscription(Image, f"{base}/image_raw", self.on_image, mode=p.sensor_qos)
        self.create_sensor_subscription(CameraInfo, f"{base}/camera_info", self.on_camera_info, mode=p.sensor_qos)
        self.get_logger().info(f"stockpile photos on {base}/image_raw: model {p.model}, ball "
                               f"{p.ball_diameter_m * 1000:.1f} mm, 3D FER {p.fer_3d}, Gs {p.specific_gravity}")

    def on_camera_info(self, message: CameraInfo) -> None:
        try:
            self.camera = camera_info_to_intrinsics(message)
        except ConversionError as error:
            kept = "the last good one kept" if self.camera is not None else "none applied"
            self.diagnostics.diagnose("camera_info", f"ignored ({kept}): {error}", inputs=0)

    def on_image(self, message: Image) -> None:
        self.diagnostics.count("received")
        stamp = stamp_to_ns(message.header.stamp)
        try:
            rgb = image_to_rgb(message, max_pixels=self.parameters.max_image_pixels,
                               max_aspect_ratio=self.parameters.max_aspect_ratio)
        except ConversionError as error:
            self.diagnostics.diagnose("image_raw", f"image at {stamp} ns refused: {error}", stamp_ns=stamp)
            return
        self.diagnostics.inspect("image_raw", message)
        self.worker.submit(WorkItem((rgb, self.camera, message.header), stamp))

    @property
    def sample_id(self) -> str:
        return self.parameters.sample_id if self.run.sample == 1 else f"{self.parameters.sample_id}-{self.run.sample}"

    def on_get_gradation(self, request: GetGradation.Request, response: GetGradation.Response):
        if request.sample_id and request.sample_id != self.sample_id:
            response.success = False
            response.message = f"sample {request.sample_id!r} is not kept: only the current one, {self.sample_id!r}"
            return response
        try:
            reports = self.run.reports(request.metric, list(request.bin_edges) or None)
        except ValueError as error:
            response.success, response.message = False, str(error)
            return response
        verdict = self.run.spec_verdict(self.spec) if self.spec is not None else None
        response.reports = [gradation_to_msg(report, [summary], sample_id=self.sample_id, verdict=verdict)
                            for report, summary in reports.values()]
        response.success = True
        if request.reset:
            self.run.reset()
            response.message = f"new sample {self.sample_id}"
        return response

    def on_reset(self, request: Trigger.Request, response: Trigger.Response):
        ended = self.sample_id
        self.run.reset()
        response.success, response.message = True, f"sample {ended} ended; new sample {self.sample_id}"
        self.get_logger().info(response.message)
        return response

    def destroy_node(self) -> None:
        self.worker.stop()
        super().destroy_node()

    def _segment(self, item: WorkItem) -> None:
        rgb, camera, header = item.payload
        result = self.run.analyse(rgb, camera)
        self.diagnostics.count("answered")
        for note in result.notes:
            self.diagnostics.diagnose("image_raw", f"image at {item.stamp_ns} ns: {note}", inputs=0,
                                      stamp_ns=item.stamp_ns)
        self.instances_publisher.publish(instances2d_to_msg(result.analysis, header,
                                                            specific_gravity=self.config.specific_gravity))
        self.labels_publisher.publish(numpy_to_image(result.labels, "mono16", header))
        self.overlay_publisher.publish(numpy_to_image(result.overlay, "rgb8", header))
        if result.run_gradations:
            sample = self.sample_id
            for name, photo in result.analysis.gradations.items():
                self.image_gradation_publisher.publish(gradation_to_msg(
                    photo, [result.photo_summaries[name]], sample_id=f"{sample}/{item.stamp_ns}", header=header))
            verdict = self.run.spec_verdict(self.spec) if self.spec is not None else None
            for name, run in result.run_gradations.items():
                self.gradation_publisher.publish(gradation_to_msg(run, [result.run_summaries[name]], sample_id=sample,
                                                                  header=header, verdict=verdict))
        self.get_logger().info(f"image at {item.stamp_ns} ns: {len(result.analysis.rocks)} rocks, scale "
                               f"{result.analysis.scale.source}, {result.size_note}")


def main(args=None) -> int:
    return run_node(Stockpile2DNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
