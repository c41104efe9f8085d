"""A corpus of bad sensor messages for replay tests: what broken drivers and links send.
Each case is (name, message, the words its diagnostic must contain). bad_*: refused with a
diagnostic; odd_*: still answered, with a diagnostic that names what is odd. Stamps that
repeat or run backwards are a property of a stream, built by the tests' bags."""

from __future__ import annotations

import copy

import numpy as np
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField

__all__ = ["bad_camera_infos", "bad_clouds", "bad_images", "odd_clouds", "odd_images"]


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
    # a line, not a frame: a network would enlarge its short side to hundreds of pixels
    variant("extreme_aspect_ratio", "aspect ratio", width=100_000, height=1, step=300_000, data=bytes(300_000))
    return cases


def odd_images(good: Image) -> list[tuple[str, Image, str]]:
    """Variants of a good Image that still convert, each with the words of its note."""
    cases = []
    variant = _variants(good, cases)
    variant("data_too_long", "more than step*height", data=bytes(good.data) + bytes(good.step))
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
    for count in (3, 100):                 # no OpenCV model: cv2.undistort would raise on the next image
        wrong = copy.deepcopy(good)
        wrong.d = [0.01] * count
        cases.append((f"distortion_of_{count}", wrong, f"{count} coefficients"))
    nan_d = copy.deepcopy(good)
    nan_d.d = [float("nan"), 0.0, 0.0, 0.0, 0.0]
    cases.append(("nan_distortion", nan_d, "non-finite"))
    inf_k = copy.deepcopy(good)
    inf_k.k = [float("inf")] + list(good.k)[1:]
    cases.append(("inf_k", inf_k, "non-finite"))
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


def odd_clouds(good: PointCloud2) -> list[tuple[str, PointCloud2, str]]:
    """Variants of a good xyz float32 PointCloud2 that are still segmented, with their note."""
    cases = []
    variant = _variants(good, cases)
    variant("data_too_long", "more than row_step*height", data=bytes(good.data) + bytes(good.point_step * 3))
    far = copy.deepcopy(good)
    x = next(f for f in good.fields if f.name == "x")
    points = np.frombuffer(bytes(far.data), np.uint8).reshape(-1, good.point_step).copy()
    points[::13, x.offset:x.offset + 4] = np.frombuffer(np.float32(1e30).tobytes(), np.uint8)  # beyond any rig
    far.data = points.tobytes()
    cases.append(("far_points", far, "farther than max_range_m"))
    return cases
