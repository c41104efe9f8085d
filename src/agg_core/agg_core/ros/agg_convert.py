"""Conversions between agg_core's measurement types and agg_msgs, in one place."""

from __future__ import annotations

from dataclasses import fields

from agg_core.gradation import Gradation, MetricSummary
from agg_core.morphology2d import Morphology2D
from agg_core.morphology3d import Morphology3D
from agg_msgs.msg import GradationReport
from agg_msgs.msg import MetricSummary as MetricSummaryMsg
from agg_msgs.msg import Morphology2D as Morphology2DMsg
from agg_msgs.msg import Morphology3D as Morphology3DMsg

__all__ = ["gradation_to_msg", "morphology2d_to_msg", "morphology3d_to_msg"]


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
