"""numpy <-> sensor_msgs conversions: Image, PointCloud2, CameraInfo, Header.

Written here because cv_bridge and sensor_msgs_py are not available as wheels (and
cv_bridge's Python part breaks on NumPy 2). The traps those modules handle are handled here
too: row padding (`step`, `row_step`), endianness, field offsets and datatypes, encodings.
Where they `assert`, these functions raise ConversionError naming the reason.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import cv2
import numpy as np
from agg_core.errors import ConversionError
from builtin_interfaces.msg import Time
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from std_msgs.msg import Header

__all__ = [
    "pointcloud2_to_xyz_viewpoints",
    "IMAGE_ENCODINGS",
    "DEFAULT_MAX_ASPECT_RATIO",
    "input_oddities",
    "navsat_fix",
    "CameraIntrinsics",
    "camera_info_to_intrinsics",
    "compressed_image_to_rgb",
    "rgb_to_compressed_image",
    "image_to_numpy",
    "intrinsics_to_camera_info",
    "make_header",
    "ns_to_stamp",
    "numpy_to_image",
    "pack_rgb",
    "pointcloud2_to_structured",
    "pointcloud2_to_xyz",
    "stamp_to_ns",
    "structured_to_pointcloud2",
    "xyz_to_pointcloud2",
]

_NATIVE_BIG_ENDIAN = sys.byteorder == "big"

# encoding -> (numpy dtype of one channel, channels)
IMAGE_ENCODINGS: dict[str, tuple[np.dtype, int]] = {
    "rgb8": (np.dtype(np.uint8), 3),
    "bgr8": (np.dtype(np.uint8), 3),
    "rgba8": (np.dtype(np.uint8), 4),
    "bgra8": (np.dtype(np.uint8), 4),
    "mono8": (np.dtype(np.uint8), 1),
    "rgb16": (np.dtype(np.uint16), 3),
    "bgr16": (np.dtype(np.uint16), 3),
    "rgba16": (np.dtype(np.uint16), 4),
    "bgra16": (np.dtype(np.uint16), 4),
    "mono16": (np.dtype(np.uint16), 1),
    "bayer_rggb8": (np.dtype(np.uint8), 1),
    "bayer_bggr8": (np.dtype(np.uint8), 1),
    "bayer_gbrg8": (np.dtype(np.uint8), 1),
    "bayer_grbg8": (np.dtype(np.uint8), 1),
}
_CV_DEPTHS = {"8U": np.uint8, "8S": np.int8, "16U": np.uint16, "16S": np.int16,
              "32S": np.int32, "32F": np.float32, "64F": np.float64}
for _depth, _dtype in _CV_DEPTHS.items():
    for _channels in (1, 2, 3, 4):
        IMAGE_ENCODINGS[f"{_depth}C{_channels}"] = (np.dtype(_dtype), _channels)
        IMAGE_ENCODINGS[f"{_depth.lower()}c{_channels}"] = (np.dtype(_dtype), _channels)

#: Largest image accepted by default (pixels); nodes may raise it by parameter.
DEFAULT_MAX_IMAGE_PIXELS = 64_000_000
#: Largest cloud accepted by default (points).
DEFAULT_MAX_CLOUD_POINTS = 20_000_000
# No camera we know of frames wider than 20:1 (a line-scan camera's lines are stacked into
# frames first); beyond it a network's enlargement of the short side blows the frame budget.
DEFAULT_MAX_ASPECT_RATIO = 20.0


def stamp_to_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def make_header(frame_id: str = "", stamp_ns: int = 0) -> Header:
    return Header(frame_id=frame_id, stamp=ns_to_stamp(stamp_ns))


def _image_layout(encoding: str) -> tuple[np.dtype, int]:
    try:
        return IMAGE_ENCODINGS[encoding]
    except KeyError:
        raise ConversionError(f"unknown image encoding {encoding!r}") from None


def _check_frame_budget(width: int, height: int, max_pixels: int, max_aspect_ratio: float) -> None:
    """The per-frame budget every image input shares: a pixel cap and an aspect-ratio cap."""
    if height * width > max_pixels:
        raise ConversionError(f"image of {width}x{height} exceeds the cap of {max_pixels} pixels")
    if max(width, height) > max_aspect_ratio * min(width, height):
        raise ConversionError(f"image of {width}x{height} has an aspect ratio of "
                              f"{max(width, height) / min(width, height):.0f}:1, beyond the cap of {max_aspect_ratio:g}:1")


def image_to_numpy(msg: Image, *, max_pixels: int = DEFAULT_MAX_IMAGE_PIXELS,
                   max_aspect_ratio: float = DEFAULT_MAX_ASPECT_RATIO) -> np.ndarray:
    """Decode a sensor_msgs/Image.

    Returns:
        (H, W) for one channel, else (H, W, C); dtype from the encoding, native byte order.
        Channel order is the encoding's (rgb8 stays RGB). The array is a copy only when
        row padding or byte swapping require one; otherwise it views the message buffer.
    """
    dtype, channels = _image_layout(msg.encoding)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if height == 0 or width == 0:
        raise ConversionError(f"image has zero size ({width}x{height})")
    _check_frame_budget(width, height, max_pixels, max_aspect_ratio)
    row_bytes = width * channels * dtype.itemsize
    if step < row_bytes:
        raise ConversionError(f"step {step} is smaller than width*channels*bytes = {row_bytes} ({msg.encoding})")
    buffer = np.frombuffer(msg.data, dtype=np.uint8) if not isinstance(msg.data, np.ndarray) else msg.data.view(np.uint8)
    if buffer.size < step * height:
        raise ConversionError(f"data has {buffer.size} bytes, expected step*height = {step * height}")
    rows = buffer[: step * height].reshape(height, step)[:, :row_bytes]
    if dtype.itemsize == 1:
        array = rows
    else:
        wire = dtype.newbyteorder(">" if msg.is_bigendian else "<")
        array = np.ascontiguousarray(rows).view(wire)  # copies only when rows are padded
        if wire != dtype:
            array = array.astype(dtype)
    shape = (height, width) if channels == 1 else (height, width, channels)
    return array.reshape(shape)


def input_oddities(msg) -> list[str]:
    """What is odd about an Image or PointCloud2 that still converts: more data than its
    layout says (the rest is ignored). Each is one sentence for a diagnostic."""
    data_size = len(msg.data)
    if isinstance(msg, Image):
        expected, layout = int(msg.step) * int(msg.height), "step*height"
    elif isinstance(msg, PointCloud2):
        expected = int(msg.row_step) * int(msg.height)
        layout = "row_step*height"
    else:
        return []
    if data_size > expected:
        return [f"data has {data_size} bytes, {data_size - expected} more than {layout} = {expected}: the rest ignored"]
    return []


def numpy_to_image(array: np.ndarray, encoding: str, header: Header | None = None) -> Image:
    """Encode an (H, W) or (H, W, C) array as a sensor_msgs/Image without row padding."""
    dtype, channels = _image_layout(encoding)
    if array.ndim == 2:
        array = array[:, :, None]
    if array.ndim != 3 or array.shape[2] != channels:
        raise ConversionError(f"array of shape {array.shape} does not fit encoding {encoding!r} ({channels} channels)")
    if array.dtype != dtype:
        raise ConversionError(f"array dtype {array.dtype} does not fit encoding {encoding!r} ({dtype})")
    height, width = array.shape[:2]
    msg = Image()
    if header is not None:
        msg.header = header
    msg.height, msg.width, msg.encoding = height, width, encoding
    msg.is_bigendian = int(_NATIVE_BIG_ENDIAN)
    msg.step = width * channels * dtype.itemsize
    msg.data = np.ascontiguousarray(array).tobytes()
    return msg


#: 8-bit encodings image_to_rgb converts, and how (None: already RGB)
RGB_CONVERSIONS = {"rgb8": None, "bgr8": cv2.COLOR_BGR2RGB, "rgba8": cv2.COLOR_RGBA2RGB, "bgra8": cv2.COLOR_BGRA2RGB,
                   "mono8": cv2.COLOR_GRAY2RGB}


def image_to_rgb(msg: Image, *, max_pixels: int = DEFAULT_MAX_IMAGE_PIXELS, accept_mono: bool = True,
                 why_colour: str = "", max_aspect_ratio: float = DEFAULT_MAX_ASPECT_RATIO) -> np.ndarray:
    """An 8-bit RGB (H, W, 3) array from rgb8, bgr8, rgba8, bgra8 (and mono8, repeated to
    three channels, unless `accept_mono` is false: colour methods say why in `why_colour`).
    Anything else is refused with the encodings accepted."""
    accepted = [e for e in RGB_CONVERSIONS if accept_mono or e != "mono8"]
    if msg.encoding not in accepted:
        reason = f": {why_colour}" if why_colour else ""
        raise ConversionError(f"encoding {msg.encoding!r} not supported (need one of {', '.join(accepted)}){reason}")
    array = image_to_numpy(msg, max_pixels=max_pixels, max_aspect_ratio=max_aspect_ratio)
    code = RGB_CONVERSIONS[msg.encoding]
    return cv2.cvtColor(array, code) if code is not None else np.ascontiguousarray(array)


def compressed_image_to_rgb(msg, *, max_pixels: int = DEFAULT_MAX_IMAGE_PIXELS,
                            max_aspect_ratio: float = DEFAULT_MAX_ASPECT_RATIO) -> np.ndarray:
    """An 8-bit RGB (H, W, 3) array from sensor_msgs/CompressedImage (jpeg or png, as
    image_transport's compressed plugin publishes; the format string may carry the raw
    encoding first, e.g. "rgb8; jpeg compressed bgr8")."""
    kind = msg.format.lower()
    if not any(name in kind for name in ("jpeg", "jpg", "png")):
        raise ConversionError(f"compressed format {msg.format!r} not supported (need jpeg or png)")
    data = np.frombuffer(bytes(msg.data), np.uint8)
    if data.size == 0:
        raise ConversionError("compressed image has no data")
    bgr = cv2.imdecode(data, cv2.IMREAD_COLOR)
    if bgr is None:
        raise ConversionError(f"compressed image ({msg.format!r}, {data.size} bytes) could not be decoded")
    _check_frame_budget(bgr.shape[1], bgr.shape[0], max_pixels, max_aspect_ratio)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def rgb_to_compressed_image(rgb: np.ndarray, header: Header | None = None, *, quality: int = 95):
    """sensor_msgs/CompressedImage (jpeg) of an RGB array, format as image_transport writes it."""
    from sensor_msgs.msg import CompressedImage

    ok, data = cv2.imencode(".jpg", cv2.cvtColor(np.asarray(rgb, np.uint8), cv2.COLOR_RGB2BGR),
                            [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ConversionError("jpeg encoding failed")
    return CompressedImage(header=header or Header(), format="rgb8; jpeg compressed bgr8", data=data.tobytes())


def navsat_fix(latitude_deg: float, longitude_deg: float, altitude_m: float, header: Header | None = None):
    """sensor_msgs/NavSatFix of a GPS position (altitude NaN where unknown), covariance unknown."""
    from sensor_msgs.msg import NavSatFix, NavSatStatus

    message = NavSatFix(header=header or Header(), latitude=float(latitude_deg), longitude=float(longitude_deg),
                        altitude=float(altitude_m), position_covariance_type=NavSatFix.COVARIANCE_TYPE_UNKNOWN)
    message.status.status, message.status.service = NavSatStatus.STATUS_FIX, NavSatStatus.SERVICE_GPS
    return message


def pack_rgb(rgb: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colours as the uint32 `rgb` field PCL and RViz read (0x00RRGGBB)."""
    rgb = np.asarray(rgb).astype(np.uint32)
    return (rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]


# PointField datatype -> numpy dtype
_POINTFIELD_DTYPES = {
    PointField.INT8: np.dtype(np.int8),
    PointField.UINT8: np.dtype(np.uint8),
    PointField.INT16: np.dtype(np.int16),
    PointField.UINT16: np.dtype(np.uint16),
    PointField.INT32: np.dtype(np.int32),
    PointField.UINT32: np.dtype(np.uint32),
    PointField.FLOAT32: np.dtype(np.float32),
    PointField.FLOAT64: np.dtype(np.float64),
}
_DTYPE_POINTFIELDS = {dtype: code for code, dtype in _POINTFIELD_DTYPES.items()}


def pointcloud2_to_structured(msg: PointCloud2, *, max_points: int = DEFAULT_MAX_CLOUD_POINTS) -> np.ndarray:
    """Decode a sensor_msgs/PointCloud2 into a structured array.

    Returns:
        (H*W,) structured array with one field per PointField (count > 1 becomes a
        sub-array), native byte order, points in row-major order. NaN points are kept.
    """
    height, width = int(msg.height), int(msg.width)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    count = height * width
    if count > max_points:
        raise ConversionError(f"cloud of {count} points exceeds the cap of {max_points} points")
    if not msg.fields:
        raise ConversionError("cloud has no fields")
    if point_step <= 0 and count > 0:
        raise ConversionError(f"point_step is {point_step}")
    if row_step < width * point_step:
        raise ConversionError(f"row_step {row_step} is smaller than width*point_step = {width * point_step}")
    names, formats, offsets = [], [], []
    order = ">" if msg.is_bigendian else "<"
    for field in msg.fields:
        if field.datatype not in _POINTFIELD_DTYPES:
            raise ConversionError(f"field {field.name!r} has unknown datatype {field.datatype}")
        if field.name in names:
            raise ConversionError(f"field {field.name!r} appears twice")
        base = _POINTFIELD_DTYPES[field.datatype].newbyteorder(order)
        n = max(int(field.count), 1)
        end = int(field.offset) + base.itemsize * n
        if end > point_step:
            raise ConversionError(
                f"field {field.name!r} ends at byte {end}, beyond point_step {point_step}")
        names.append(field.name)
        formats.append(base if n == 1 else (base, (n,)))
        offsets.append(int(field.offset))
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": point_step})
    if count == 0:
        return np.zeros(0, dtype=dtype).astype(dtype.newbyteorder("="))
    buffer = np.frombuffer(msg.data, dtype=np.uint8) if not isinstance(msg.data, np.ndarray) else msg.data.view(np.uint8)
    needed = row_step * (height - 1) + width * point_step
    if buffer.size < needed:
        raise ConversionError(f"data has {buffer.size} bytes, expected at least {needed}")
    if row_step == width * point_step:
        raw = buffer[: count * point_step]
    else:
        raw = np.ascontiguousarray(
            np.lib.stride_tricks.as_strided(buffer, shape=(height, width * point_step), strides=(row_step, 1)))
    points = raw.view(dtype)
    if bool(msg.is_bigendian) != _NATIVE_BIG_ENDIAN:
        points = points.astype(dtype.newbyteorder("="))
    return points.reshape(-1)


def pointcloud2_to_xyz(msg: PointCloud2, *, skip_nans: bool = True,
                       max_points: int = DEFAULT_MAX_CLOUD_POINTS) -> np.ndarray:
    """Points of a cloud as (N, 3) float32, in metres, in the message's frame."""
    points = pointcloud2_to_structured(msg, max_points=max_points)
    missing = [axis for axis in "xyz" if axis not in (points.dtype.names or ())]
    if missing:
        raise ConversionError(f"cloud has no field(s) {', '.join(missing)}")
    for axis in "xyz":
        if points.dtype[axis].kind != "f" or points.dtype[axis].shape:
            raise ConversionError(f"field {axis!r} is {points.dtype[axis]}, expected a float scalar")
    xyz = np.stack([points[axis] for axis in "xyz"], axis=-1).astype(np.float32, copy=False)
    if skip_nans:
        xyz = xyz[np.isfinite(xyz).all(axis=1)]
    return xyz


def pointcloud2_to_xyz_viewpoints(msg: PointCloud2, *, max_points: int = DEFAULT_MAX_CLOUD_POINTS
                                  ) -> tuple[np.ndarray, np.ndarray | None]:
    """The cloud's finite points (N, 3) float32 and, when it has float fields vp_x, vp_y,
    vp_z (a merged LiDAR cloud's per-point scanner origin), the same points' viewpoints
    (N, 3); None when it has not."""
    from agg_core.cloudprep import VIEWPOINT_FIELDS

    points = pointcloud2_to_structured(msg, max_points=max_points)
    xyz = pointcloud2_to_xyz(msg, skip_nans=False, max_points=max_points)
    finite = np.isfinite(xyz).all(axis=1)
    names = points.dtype.names or ()
    if not all(n in names and points.dtype[n].kind == "f" and not points.dtype[n].shape for n in VIEWPOINT_FIELDS):
        return xyz[finite], None
    viewpoints = np.stack([points[n] for n in VIEWPOINT_FIELDS], axis=-1).astype(np.float32, copy=False)
    return xyz[finite], viewpoints[finite]


def structured_to_pointcloud2(points: np.ndarray, header: Header | None = None, *,
                              height: int = 1) -> PointCloud2:
    """Encode a structured array (fields of PointField dtypes) as a packed PointCloud2."""
    if points.dtype.names is None:
        raise ConversionError("points must be a structured array")
    points = np.ascontiguousarray(points.reshape(-1))
    packed = np.zeros(points.shape, dtype=np.dtype([(n, points.dtype[n]) for n in points.dtype.names]).newbyteorder("="))
    fields = []
    for name in points.dtype.names:
        field_dtype = points.dtype[name]
        base, count = (field_dtype.subdtype if field_dtype.subdtype else (field_dtype, ()))
        base = base.newbyteorder("=")
        if base not in _DTYPE_POINTFIELDS:
            raise ConversionError(f"field {name!r} has dtype {base}, which PointField cannot carry")
        packed[name] = points[name]
        fields.append(PointField(name=name, offset=packed.dtype.fields[name][1],
                                 datatype=_DTYPE_POINTFIELDS[base], count=int(np.prod(count)) if count else 1))
    if points.size % height:
        raise ConversionError(f"{points.size} points do not fill {height} rows")
    msg = PointCloud2()
    if header is not None:
        msg.header = header
    msg.height = height
    msg.width = points.size // height if height else 0
    msg.fields = fields
    msg.is_bigendian = _NATIVE_BIG_ENDIAN
    msg.point_step = packed.dtype.itemsize
    msg.row_step = msg.point_step * msg.width
    msg.is_dense = bool(all(np.isfinite(packed[n]).all() for n in packed.dtype.names
                            if packed.dtype[n].kind == "f"))
    msg.data = packed.tobytes()
    return msg


def xyz_to_pointcloud2(xyz: np.ndarray, header: Header | None = None, **extra_fields: np.ndarray) -> PointCloud2:
    """Encode (N, 3) points in metres (plus optional per-point fields of shape (N,)) as PointCloud2."""
    xyz = np.asarray(xyz)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ConversionError(f"xyz must have shape (N, 3), got {xyz.shape}")
    descr = [("x", np.float32), ("y", np.float32), ("z", np.float32)]
    for name, values in extra_fields.items():
        values = np.asarray(values)
        if values.shape != (xyz.shape[0],):
            raise ConversionError(f"field {name!r} has shape {values.shape}, expected ({xyz.shape[0]},)")
        descr.append((name, values.dtype))
    points = np.zeros(xyz.shape[0], dtype=descr)
    points["x"], points["y"], points["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    for name, values in extra_fields.items():
        points[name] = values
    return structured_to_pointcloud2(points, header)


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics. k: (3, 3) float64 in pixels; distortion: (N,) float64."""

    width: int
    height: int
    k: np.ndarray
    distortion: np.ndarray
    distortion_model: str

    @property
    def fx(self) -> float:
        return float(self.k[0, 0])

    @property
    def fy(self) -> float:
        return float(self.k[1, 1])

    @property
    def cx(self) -> float:
        return float(self.k[0, 2])

    @property
    def cy(self) -> float:
        return float(self.k[1, 2])


#: distortion vectors OpenCV's undistortion takes: k1 k2 p1 p2 [k3 [k4 k5 k6 [s1-s4 [tx ty]]]]
_DISTORTION_LENGTHS = (0, 4, 5, 8, 12, 14)


def camera_info_to_intrinsics(msg: CameraInfo) -> CameraIntrinsics:
    """A CameraInfo's intrinsics, validated: a message OpenCV could not use (non-finite or
    non-positive focal length, zero size, a distortion vector of a length no model has, or
    non-finite) is a ConversionError naming the field, before anything applies it."""
    k = np.asarray(msg.k, dtype=np.float64).reshape(3, 3)
    if not np.isfinite(k).all():
        raise ConversionError("camera matrix K has non-finite entries")
    if k[0, 0] <= 0 or k[1, 1] <= 0:
        raise ConversionError(f"focal length must be positive (fx={k[0, 0]}, fy={k[1, 1]})")
    if msg.width == 0 or msg.height == 0:
        raise ConversionError(f"camera info has zero size ({msg.width}x{msg.height})")
    distortion = np.asarray(msg.d, dtype=np.float64)
    if len(distortion) not in _DISTORTION_LENGTHS:
        raise ConversionError(f"distortion D has {len(distortion)} coefficients: OpenCV's models take "
                              f"{', '.join(str(n) for n in _DISTORTION_LENGTHS[1:])} (or none)")
    if not np.isfinite(distortion).all():
        raise ConversionError("distortion D has non-finite coefficients")
    return CameraIntrinsics(width=int(msg.width), height=int(msg.height), k=k,
                            distortion=distortion, distortion_model=msg.distortion_model or "plumb_bob")


def intrinsics_to_camera_info(intrinsics: CameraIntrinsics, header: Header | None = None) -> CameraInfo:
    msg = CameraInfo()
    if header is not None:
        msg.header = header
    msg.width, msg.height = intrinsics.width, intrinsics.height
    msg.distortion_model = intrinsics.distortion_model
    msg.d = [float(v) for v in intrinsics.distortion]
    msg.k = [float(v) for v in intrinsics.k.reshape(-1)]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    p = np.zeros((3, 4))
    p[:, :3] = intrinsics.k
    msg.p = [float(v) for v in p.reshape(-1)]
    return msg
