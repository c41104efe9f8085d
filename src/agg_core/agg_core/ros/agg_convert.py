"""Conversions between agg_core's measurement types and agg_msgs, in one place."""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from agg_core.gradation import Gradation, MetricSummary
from agg_core.morphology2d import Morphology2D
from agg_core.morphology3d import Morphology3D
from agg_msgs.msg import GradationReport
from agg_msgs.msg import Mask as MaskMsg
from agg_msgs.msg import MetricSummary as MetricSummaryMsg
from agg_msgs.msg import Morphology2D as Morphology2DMsg
from agg_msgs.msg import Morphology3D as Morphology3DMsg

__all__ = ["gradation_to_msg", "mask_to_msg", "morphology2d_to_msg", "morphology3d_to_msg", "msg_to_mask"]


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
                     header=None) -> GradationReport:
    message = GradationReport(sample_id=sample_id, size_metric=gradation.size_metric, size_unit=gradation.size_unit,
                              weighting=gradation.weighting, bin_edges=[float(v) for v in gradation.bin_edges],
                              counts=[int(v) for v in gradation.counts],
                              percent_passing=[float(v) for v in gradation.percent_passing],
                              sample_size=gradation.sample_size, rejected_count=int(gradation.rejected),
                              filters_applied=list(gradation.filters))
    if header is not None:
        message.header = header
    message.summaries = [MetricSummaryMsg(name=s.name, unit=s.unit, count=s.count, mean=s.mean, std=s.std, min=s.min,
                                          max=s.max, percentiles=list(s.percentiles),
                                          percentile_values=list(s.percentile_values)) for s in summaries]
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
