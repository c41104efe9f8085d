"""A corpus of bad sensor messages for replay tests: what broken drivers and links send.
Each case is (name, message, the words its diagnostic must contain)."""

from __future__ import annotations

import copy

import numpy as np
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField

__all__ = ["bad_camera_infos", "bad_clouds", "bad_images"]


def _variants(good, cases: list):
    """A function adding (name, a copy of `good` with `fields` changed, reason) to `cases`."""

    def variant(name: str, reason: str, **fields) -> None:
        message = copy.deepcopy(good)
        for key, value in fields.items():
            setattr(message, key, value)
        cases.append((name, message, reason))

    return variant


def bad_images(good: Image) -> list[tuple[str, Image, str]]:
    """Broken variants of a good rgb8 Image (same header)."""
    cases = []
    variant = _variants(good, cases)

    row = good.width * 3
    variant("step_too_small", "smaller than width", step=row - 1)
    variant("data_too_short", "expected step*height", data=bytes(good.data)[: row * good.height // 2])
    variant("unknown_encoding", "not supported", encoding="weird8")
    variant("mono_encoding", "not supported", encoding="mono8", step=good.width,
            data=bytes(good.width * good.height))
    variant("zero_size", "zero size", width=0, height=0, step=0, data=b"")
    variant("absurd_size", "exceeds the cap", width=200_000, height=200_000, step=600_000, data=b"")
    return cases


def bad_camera_infos(good: CameraInfo) -> list[tuple[str, CameraInfo, str]]:
    cases = []
    zero = copy.deepcopy(good)
    zero.k = [0.0] * 9
    cases.append(("zero_focal_length", zero, "focal length"))
    nan = copy.deepcopy(good)
    nan.k = [float("nan")] * 9
    cases.append(("non_finite_k", nan, "non-finite"))
    empty = copy.deepcopy(good)
    empty.width = empty.height = 0
    cases.append(("zero_size", empty, "zero size"))
    return cases


def bad_clouds(good: PointCloud2) -> list[tuple[str, PointCloud2, str]]:
    """Broken variants of a good xyz float32 PointCloud2."""
    cases = []
    variant = _variants(good, cases)

    fields = list(good.fields)
    variant("missing_z", "no field", fields=[f for f in fields if f.name != "z"])
    mistyped = [PointField(name=f.name, offset=f.offset, datatype=0 if f.name == "x" else f.datatype, count=f.count)
                for f in fields]
    variant("mistyped_x", "datatype", fields=mistyped)
    variant("point_step_too_small", "point_step", point_step=4)
    variant("data_too_short", "bytes", data=bytes(good.data)[: len(good.data) // 2])
    variant("absurd_size", "cap", width=2_000_000_000, row_step=good.point_step * 2_000_000_000)
    nan = copy.deepcopy(good)
    values = np.frombuffer(bytes(nan.data), np.float32).copy()
    values[::7] = np.nan
    values[1::11] = np.inf
    nan.data = values.tobytes()
    cases.append(("nan_and_inf", nan, ""))          # parses; the consumer drops the non-finite points
    empty = copy.deepcopy(good)
    empty.width, empty.row_step, empty.data = 0, 0, b""
    cases.append(("empty", empty, ""))              # parses to no points; the consumer says so
    return cases
