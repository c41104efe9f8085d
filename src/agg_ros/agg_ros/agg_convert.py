"""Conversions between agg_core's measurement types and agg_msgs, in one place."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
from agg_core.errors import ConversionError
from agg_core.gradation import D_PERCENTS, Gradation, MetricSummary
from agg_core.morphology2d import Morphology2D
from agg_core.morphology3d import Morphology3D
from agg_core.rocks import RockRow
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import RegionOfInterest

from agg_msgs.msg import (
    CompletedShape,
    CompletedShapeArray,
    GradationReport,
    Instance2D,
    Instance2DArray,
    Instance3D,
    Instance3DArray,
    OrientedBox,
    StockpileVolume,
    VolumeCorrection,
)
from agg_msgs.msg import Mask as MaskMsg
from agg_msgs.msg import MetricSummary as MetricSummaryMsg
from agg_msgs.msg import Morphology2D as Morphology2DMsg
from agg_msgs.msg import Morphology3D as Morphology3DMsg
from agg_ros.convert import pointcloud2_to_xyz, structured_to_pointcloud2, xyz_to_pointcloud2

__all__ = ["completed_cloud_to_msg", "completed_shapes_to_msg", "completed_to_rows", "gradation_to_msg",
           "instances2d_to_msg", "instances2d_to_rows", "instances3d_from_msg", "instances3d_to_msg",
           "mask_to_msg", "morphology2d_to_msg", "morphology3d_to_msg", "msg_to_mask", "particle_volume_to_row",
           "pile_volume_to_msg"]


def _fill(message, value) -> object:
    """Copy the dataclass's fields the message also has (both use the same SI names); a
    missing value leaves every float NaN."""
    slots = message.get_fields_and_field_types()
    for name, kind in slots.items():
        if kind == "double":
            setattr(message, name, float("nan"))
    if value is not None:
        for item in fields(value):
            if item.name in slots:
                setattr(message, item.name, float(getattr(value, item.name)))
    return message


def morphology2d_to_msg(morphology: Morphology2D | None) -> Morphology2DMsg:
    return _fill(Morphology2DMsg(), morphology)


def morphology3d_to_msg(morphology: Morphology3D | None) -> Morphology3DMsg:
    return _fill(Morphology3DMsg(), morphology)


def gradation_to_msg(gradation: Gradation, summaries: list[MetricSummary] = (), *, sample_id: str = "",
                     header=None, verdict=None) -> GradationReport:
    """A GradationReport; `verdict` (agg_core.specs.SpecVerdict) fills its spec fields."""
    message = GradationReport(sample_id=sample_id, size_metric=gradation.size_metric, size_unit=gradation.size_unit,
                              weighting=gradation.weighting, bin_edges=[float(v) for v in gradation.bin_edges],
                              counts=[int(v) for v in gradation.counts],
                              percent_passing=[float(v) for v in gradation.percent_passing],
                              d_percents=list(D_PERCENTS), d_values=[float(v) for v in gradation.d_values(D_PERCENTS)],
                              sample_size=gradation.sample_size, rejected_count=int(gradation.rejected),
                              filters_applied=list(gradation.filters))
    if header is not None:
        message.header = header
    message.summaries = [MetricSummaryMsg(name=s.name, unit=s.unit, count=s.count, mean=s.mean, std=s.std, min=s.min,
                                          max=s.max, percentiles=list(s.percentiles),
                                          percentile_values=list(s.percentile_values)) for s in summaries]
    if verdict is not None:
        spec = verdict.spec
        message.spec, message.spec_standard, message.spec_measure = spec.name, spec.standard, spec.measure
        message.spec_basis, message.spec_verdict = spec.basis, verdict.status
        message.spec_percents = [float(p.point.percent) for p in verdict.points]
        message.spec_low = [float(p.point.low_si) for p in verdict.points]
        message.spec_high = [float(p.point.high_si) for p in verdict.points]
        message.spec_d_values = [float(p.value_si) for p in verdict.points]
        message.spec_ci_low = [float(p.low_ci_si) for p in verdict.points]
        message.spec_ci_high = [float(p.high_ci_si) for p in verdict.points]
        message.spec_point_verdicts = [p.status for p in verdict.points]
    return message


def mask_to_msg(mask: np.ndarray, *, offset: tuple[int, int] = (0, 0), shape: tuple[int, int] | None = None) -> MaskMsg:
    """A binary mask as COCO's uncompressed RLE: run lengths in column-major order over the
    image, starting with background (a zero first run when the mask starts on foreground).
    `mask` may be a crop at `offset` (row, column) of an image of `shape`: the runs are
    computed from the crop's pixels only, so hundreds of small rocks stay cheap."""
    mask = np.asarray(mask, bool)
    height, width = shape if shape is not None else mask.shape
    rows, columns = np.nonzero(mask.T)                      # column-major order of the crop
    # np.nonzero of the transpose yields (column, row) pairs in column-major order
    index = (rows + offset[1]) * height + (columns + offset[0])
    total = height * width
    if not len(index):
        return MaskMsg(encoding=MaskMsg.ENCODING_RLE, height=int(height), width=int(width), rle_counts=[int(total)])
    breaks = np.flatnonzero(np.diff(index) > 1)
    starts = np.concatenate([[index[0]], index[breaks + 1]])
    ends = np.concatenate([index[breaks] + 1, [index[-1] + 1]])
    gaps = starts - np.concatenate([[0], ends[:-1]])
    runs = np.empty(2 * len(starts) + 1, np.int64)
    runs[0:-1:2], runs[1:-1:2], runs[-1] = gaps, ends - starts, total - ends[-1]
    if runs[-1] == 0:
        runs = runs[:-1]
    return MaskMsg(encoding=MaskMsg.ENCODING_RLE, height=int(height), width=int(width),
                   rle_counts=[int(v) for v in runs])


def msg_to_mask(message: MaskMsg) -> np.ndarray:
    if message.encoding != MaskMsg.ENCODING_RLE:
        raise ValueError(f"mask encoding {message.encoding!r}: only {MaskMsg.ENCODING_RLE!r} is decoded here")
    counts = np.asarray(message.rle_counts, np.int64)
    if counts.sum() != message.height * message.width:
        raise ValueError(f"RLE covers {counts.sum()} pixels, the mask has {message.height * message.width}")
    values = np.arange(len(counts)) % 2 == 1
    return np.repeat(values, counts).reshape((message.height, message.width), order="F")


def instances3d_to_msg(segmentation, xyz: np.ndarray, header, *, colour: np.ndarray | None = None) -> Instance3DArray:
    """An agg_seg3d CloudSegmentation (instances with point_indices into `xyz`, score, centre,
    rotation and size of the oriented box) as an Instance3DArray; `colour`: a structured
    array of the input's colour fields, per input point, copied into each instance's cloud."""
    message = Instance3DArray(header=header, source_point_count=int(segmentation.points_in))
    for rock in segmentation.instances:
        points = xyz[rock.point_indices].astype(np.float32)
        if colour is not None:
            fields_ = [("x", np.float32), ("y", np.float32), ("z", np.float32)] + \
                      [(name, colour.dtype[name]) for name in colour.dtype.names]
            packed = np.zeros(len(points), fields_)
            packed["x"], packed["y"], packed["z"] = points.T
            for name in colour.dtype.names:
                packed[name] = colour[name][rock.point_indices]
            cloud = structured_to_pointcloud2(packed, header)
        else:
            cloud = xyz_to_pointcloud2(points, header)
        x, y, z, w = Rotation.from_matrix(rock.rotation).as_quat()
        centre, size = rock.centre_m, rock.size_m
        box = OrientedBox(center=Pose(position=Point(x=float(centre[0]), y=float(centre[1]), z=float(centre[2])),
                                      orientation=Quaternion(x=float(x), y=float(y), z=float(z), w=float(w))),
                          size_m=Vector3(x=float(size[0]), y=float(size[1]), z=float(size[2])))
        message.instances.append(Instance3D(header=header, id=int(rock.id), score=float(rock.score), label="rock",
                                            point_indices=rock.point_indices.astype(np.uint32).tolist(),
                                            points=cloud, bbox=box))
    return message


def instances3d_from_msg(message, source: np.ndarray | None
                         ) -> tuple[list[tuple[int, np.ndarray]], dict[int, str], dict[int, float]]:
    """An agg_msgs/Instance3DArray as (id, (N, 3) points) per readable instance, the reason per
    unreadable one, and every instance's score. An instance carries its points, or indices
    into `source`, the segmented cloud of the same stamp (None: not received)."""
    instances, unreadable, scores = [], {}, {}
    for instance in message.instances:
        instance_id = int(instance.id)
        scores[instance_id] = float(instance.score)
        try:
            instances.append((instance_id, _instance3d_points(instance, source)))
        except ConversionError as error:
            unreadable[instance_id] = str(error)
    return instances, unreadable, scores


def _instance3d_points(instance, source: np.ndarray | None) -> np.ndarray:
    if instance.points.width * instance.points.height > 0:
        return pointcloud2_to_xyz(instance.points, skip_nans=True).astype(np.float64)
    if len(instance.point_indices):
        if source is None:
            raise ConversionError("no points and no source cloud with its stamp (set source_cloud_topic)")
        index = np.asarray(instance.point_indices, np.int64)
        if index.max() >= len(source):
            raise ConversionError(f"point index {int(index.max())} beyond the source cloud's {len(source)} points")
        return source[index]
    raise ConversionError("no points and no point indices")


def completed_shapes_to_msg(analysis, header, *, instance_count: int) -> CompletedShapeArray:
    """A stockpile analysis (agg_complete.core.stockpile.StockpileAnalysis: rocks with their
    partial and completed points, shape percentage, morphology, masses, acceptance or a
    diagnostic) as an agg_msgs/CompletedShapeArray."""
    name, factor, detail = analysis.correction
    message = CompletedShapeArray(header=header, instance_count=int(instance_count),
                                  completed_count=analysis.completed_count, accepted_count=len(analysis.accepted),
                                  shape_percentage_threshold=float(analysis.sp_threshold))
    for rock in analysis.rocks:
        completed = rock.completed if rock.morphology is not None else np.zeros((0, 3))
        message.shapes.append(CompletedShape(
            header=header, id=rock.instance_id, partial=xyz_to_pointcloud2(rock.partial.astype(np.float32), header),
            completed=xyz_to_pointcloud2(completed.astype(np.float32), header),
            shape_percentage=float(rock.shape_percentage), instance_score=float(rock.instance_score),
            accepted=rock.accepted, diagnostic=rock.diagnostic, morphology=morphology3d_to_msg(rock.morphology),
            density_kg_m3=float(analysis.density_kg_m3), estimated_mass_kg=float(rock.mass_kg),
            volume_correction=VolumeCorrection(name=name, factor=float(factor), detail=detail),
            corrected_volume_m3=float(rock.corrected_volume_m3), corrected_mass_kg=float(rock.corrected_mass_kg)))
    return message


def completed_cloud_to_msg(analysis, header):
    """Every completed rock's points with its `instance_id` and `accepted` flag, for viewing."""
    rocks = [r for r in analysis.rocks if r.morphology is not None]
    if not rocks:
        return xyz_to_pointcloud2(np.zeros((0, 3), np.float32), header, instance_id=np.zeros(0, np.uint32),
                                  accepted=np.zeros(0, np.uint8))
    xyz = np.concatenate([r.completed for r in rocks]).astype(np.float32)
    ids = np.concatenate([np.full(len(r.completed), r.instance_id, np.uint32) for r in rocks])
    accepted = np.concatenate([np.full(len(r.completed), r.accepted, np.uint8) for r in rocks])
    return xyz_to_pointcloud2(xyz, header, instance_id=ids, accepted=accepted)


def instances2d_to_msg(analysis, header, *, specific_gravity: float) -> Instance2DArray:
    """A photo's analysis (agg_segment2d.core.stockpile_photo.PhotoAnalysis: its instance
    image, measured rocks, ball and scale) as an agg_msgs/Instance2DArray: per rock its RLE
    mask, score, bbox, border flag, 2D morphology, ellipsoid volume and mass; the ball as
    `calibration_ball`."""
    shape = analysis.instances.labels.shape
    message = Instance2DArray(header=header, image_height=int(shape[0]), image_width=int(shape[1]))
    message.scale_m_per_px = float(analysis.scale.m_per_px)
    message.scale_source = analysis.scale.source
    message.ball_diameter_px = float(analysis.ball.diameter_px) if analysis.ball is not None else 0.0
    nan = float("nan")
    for rock in analysis.rocks:
        x, y, w, h = rock.bbox_xywh
        instance = Instance2D(header=header, id=rock.instance, score=float(rock.score), label="rock",
                              bbox=RegionOfInterest(x_offset=x, y_offset=y, width=w, height=h),
                              touches_border=rock.touches_border)
        instance.mask = mask_to_msg(rock.mask(analysis.instances.labels), shape=shape,
                                    offset=(rock.window[0].start, rock.window[1].start))
        instance.morphology = morphology2d_to_msg(rock.morphology)
        instance.morphology.scale_m_per_px = float(analysis.scale.m_per_px)
        ellipsoid = rock.ellipsoid
        instance.ellipsoid_volume_m3 = float(ellipsoid.volume_m3) if ellipsoid else nan
        instance.estimated_mass_kg = float(ellipsoid.mass_kg(specific_gravity)) if ellipsoid else nan
        instance.fer_3d_rejected = bool(ellipsoid.fer_rejected) if ellipsoid else False
        message.instances.append(instance)
    if analysis.ball is not None:
        ys, xs = np.nonzero(analysis.ball.mask)
        ball = Instance2D(header=header, id=len(analysis.rocks) + 1, score=1.0, label="calibration_ball",
                          bbox=RegionOfInterest(x_offset=int(xs.min()), y_offset=int(ys.min()),
                                                width=int(np.ptp(xs) + 1), height=int(np.ptp(ys) + 1)))
        ball.mask = mask_to_msg(analysis.ball.mask)
        ball.morphology = morphology2d_to_msg(None)
        ball.ellipsoid_volume_m3 = ball.estimated_mass_kg = nan
        message.instances.append(ball)
    return message


# -- per-rock rows (agg_core.rocks) of the result messages --------------------------------------------
def _stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def instances2d_to_rows(array, *, source: str, sample_id: str = "", filters: list[str] = ()) -> list[RockRow]:
    """The rocks of a stockpile_2d Instance2DArray (the calibration ball left out). A rock
    counts unless the gradation leaves out rocks cut by the image border and it is one, or
    the photo had no scale."""
    rows = []
    border_filter = "touches_border=false" in filters
    for instance in array.instances:
        if instance.label != "rock":
            continue
        m = instance.morphology
        why = ""
        if array.scale_source == "none":
            why = "no scale in this photo: sizes in pixels only"
        elif border_filter and instance.touches_border:
            why = "cut by the image border"
        elif not math.isfinite(instance.estimated_mass_kg):
            why = "no mass estimate"
        rows.append(RockRow(source=source, kind="photo", stamp_ns=_stamp_ns(array.header),
                            frame_id=array.header.frame_id, sample_id=sample_id, rock_id=int(instance.id),
                            scale_source=array.scale_source, counted=not why, why_not=why, filters=", ".join(filters),
                            equivalent_diameter_m=m.equivalent_diameter_m, longest_dimension_m=m.feret_max_m,
                            intermediate_dimension_m=m.feret_min_m, flat_elongated_ratio=m.flat_elongated_ratio,
                            circularity=m.circularity, area_m2=m.area_m2, volume_m3=instance.ellipsoid_volume_m3,
                            mass_kg=instance.estimated_mass_kg, score=float(instance.score)))
    return rows


def completed_to_rows(array, *, source: str, sample_id: str = "", filters: list[str] = ()) -> list[RockRow]:
    """The rocks of a shape_completion CompletedShapeArray: each counts when accepted (completed,
    and through the shape-percentage and instance-score filters); why not, from its diagnostic or
    the filter it failed. Mass and volume as the gradation uses them (corrected where asked)."""
    rows = []
    for shape in array.shapes:
        m = shape.morphology
        why = ""
        if not shape.accepted:
            if shape.diagnostic:
                why = shape.diagnostic
            elif shape.shape_percentage < array.shape_percentage_threshold:
                why = f"shape percentage {shape.shape_percentage:.2f} < {array.shape_percentage_threshold:g}"
            else:
                why = f"instance score {shape.instance_score:.2f} below the filter"
        rows.append(RockRow(source=source, kind="completed", stamp_ns=_stamp_ns(array.header),
                            frame_id=array.header.frame_id, sample_id=sample_id, rock_id=int(shape.id),
                            scale_source="metric cloud", counted=bool(shape.accepted), why_not=why,
                            filters=", ".join(filters), equivalent_diameter_m=m.equivalent_spherical_diameter_m,
                            longest_dimension_m=m.longest_dimension_m, intermediate_dimension_m=m.intermediate_dimension_m,
                            shortest_dimension_m=m.shortest_dimension_m, flat_elongated_ratio=m.flat_elongated_ratio,
                            sphericity=m.sphericity, volume_m3=shape.corrected_volume_m3, mass_kg=shape.corrected_mass_kg,
                            shape_percentage=float(shape.shape_percentage), score=float(shape.instance_score)))
    return rows


def particle_volume_to_row(message, *, source: str, sample_id: str = "") -> RockRow:
    """A conveyor rock from three_view's ParticleVolume (every measured rock counts)."""
    m = message.morphology
    return RockRow(source=source, kind="three_view", stamp_ns=_stamp_ns(message.header), frame_id=message.header.frame_id,
                   sample_id=sample_id, rock_id=int(message.id), scale_source=message.calibration_source, counted=True,
                   why_not="", filters="", equivalent_diameter_m=m.equivalent_spherical_diameter_m,
                   longest_dimension_m=m.longest_dimension_m, intermediate_dimension_m=m.intermediate_dimension_m,
                   shortest_dimension_m=m.shortest_dimension_m, flat_elongated_ratio=m.flat_elongated_ratio,
                   sphericity=m.sphericity, volume_m3=message.volume_m3, mass_kg=message.estimated_mass_kg)


def pile_volume_to_msg(volume, header, *, sample_id: str = "", cell_height: str = "", bulk_density_kg_m3=None,
                       failure: str = "") -> StockpileVolume:
    """agg_msgs/StockpileVolume of an agg_core.volume.PileVolume (None with `failure`: ok false,
    the reason in message); the mass from the bulk density when one is given, else NaN."""
    message = StockpileVolume(header=header, sample_id=sample_id, cell_height=cell_height)
    density = float("nan") if bulk_density_kg_m3 is None else float(bulk_density_kg_m3)
    message.bulk_density_kg_m3 = density
    if volume is None:
        message.ok, message.message = False, failure
        for name in ("volume_m3", "footprint_m2", "max_height_m", "cell_m", "mass_kg"):
            setattr(message, name, float("nan"))
        return message
    message.ok = True
    message.volume_m3, message.footprint_m2 = float(volume.volume_m3), float(volume.footprint_m2)
    message.max_height_m, message.cell_m, message.base = float(volume.max_height_m), float(volume.cell_m), volume.base
    message.base_plane = [float(v) for v in volume.plane]
    message.points, message.filled_cells = int(volume.points), int(volume.filled_cells)
    message.mass_kg = float(volume.volume_m3 * density)
    return message
