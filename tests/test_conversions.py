"""numpy <-> Image / PointCloud2 / CameraInfo conversions (no ROS graph needed)."""

from __future__ import annotations

import numpy as np
import pytest
from agg_core.errors import ConversionError
from agg_ros.convert import (
    CameraIntrinsics,
    camera_info_to_intrinsics,
    image_to_numpy,
    intrinsics_to_camera_info,
    make_header,
    numpy_to_image,
    pointcloud2_to_structured,
    pointcloud2_to_xyz,
    stamp_to_ns,
    structured_to_pointcloud2,
    xyz_to_pointcloud2,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField


@pytest.mark.parametrize("encoding,dtype,channels", [
    ("rgb8", np.uint8, 3), ("bgr8", np.uint8, 3), ("mono8", np.uint8, 1), ("mono16", np.uint16, 1),
    ("rgba8", np.uint8, 4), ("32FC1", np.float32, 1), ("16UC3", np.uint16, 3), ("64FC1", np.float64, 1),
])
def test_image_round_trip(encoding, dtype, channels):
    rng = np.random.default_rng(1)
    shape = (7, 5) if channels == 1 else (7, 5, channels)
    array = (rng.random(shape) * 200).astype(dtype)
    message = numpy_to_image(array, encoding, make_header("cam", 1_500_000_000_123))
    assert message.step == 5 * channels * np.dtype(dtype).itemsize
    decoded = image_to_numpy(message)
    assert decoded.dtype == dtype and decoded.shape == shape
    np.testing.assert_array_equal(decoded, array)
    assert stamp_to_ns(message.header.stamp) == 1_500_000_000_123


def test_image_with_row_padding_and_big_endian():
    array = np.arange(12, dtype=np.uint16).reshape(3, 4)
    padded = np.zeros((3, 6), dtype=">u2")  # 4 pixels + 2 padding per row, big-endian
    padded[:, :4] = array
    message = Image(height=3, width=4, encoding="mono16", is_bigendian=1, step=12, data=padded.tobytes())
    np.testing.assert_array_equal(image_to_numpy(message), array)


@pytest.mark.parametrize("message,reason", [
    (Image(height=2, width=2, encoding="yuv9000", step=4, data=bytes(8)), "unknown image encoding"),
    (Image(height=0, width=2, encoding="mono8", step=2, data=b""), "zero size"),
    (Image(height=2, width=4, encoding="rgb8", step=4, data=bytes(8)), "step 4 is smaller"),
    (Image(height=2, width=2, encoding="mono8", step=2, data=bytes(3)), "data has 3 bytes"),
])
def test_bad_images_are_named(message, reason):
    with pytest.raises(ConversionError, match=reason):
        image_to_numpy(message)


def test_absurd_image_size_is_capped():
    message = Image(height=100_000, width=100_000, encoding="mono8", step=100_000, data=b"")
    with pytest.raises(ConversionError, match="exceeds the cap"):
        image_to_numpy(message)


def test_cloud_round_trip_with_extra_fields():
    rng = np.random.default_rng(2)
    xyz = rng.normal(size=(50, 3)).astype(np.float32)
    labels = np.arange(50, dtype=np.uint32)
    message = xyz_to_pointcloud2(xyz, make_header("lidar"), instance=labels)
    assert [f.name for f in message.fields] == ["x", "y", "z", "instance"]
    points = pointcloud2_to_structured(message)
    np.testing.assert_array_equal(points["instance"], labels)
    np.testing.assert_array_equal(pointcloud2_to_xyz(message), xyz)


def test_cloud_with_padding_row_step_and_big_endian():
    # x, y, z float32 big-endian at offsets 0, 4, 8 with 4 bytes padding (point_step 16),
    # 2 rows of 3 points, each row padded by 8 bytes.
    point = np.dtype({"names": ["x", "y", "z"], "formats": [">f4"] * 3, "offsets": [0, 4, 8], "itemsize": 16})
    rows = np.zeros((2, 3), dtype=point)
    values = np.arange(18, dtype=np.float32).reshape(2, 3, 3)
    for i, axis in enumerate("xyz"):
        rows[axis] = values[..., i]
    data = b"".join(row.tobytes() + bytes(8) for row in rows)
    fields = [PointField(name=a, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, a in enumerate("xyz")]
    message = PointCloud2(height=2, width=3, fields=fields, is_bigendian=True, point_step=16, row_step=56,
                          data=data, is_dense=True)
    np.testing.assert_array_equal(pointcloud2_to_xyz(message), values.reshape(-1, 3))


def test_nan_points_are_skipped_on_request():
    xyz = np.array([[0, 0, 0], [np.nan, 1, 1], [1, np.inf, 1], [2, 2, 2]], dtype=np.float32)
    message = xyz_to_pointcloud2(xyz)
    assert not message.is_dense
    assert pointcloud2_to_xyz(message).shape == (2, 3)
    assert pointcloud2_to_xyz(message, skip_nans=False).shape == (4, 3)


@pytest.mark.parametrize("mutate,reason", [
    (lambda m: setattr(m, "fields", [f for f in m.fields if f.name != "z"]), "no field"),
    (lambda m: setattr(m, "point_step", 8), "beyond point_step"),
    (lambda m: setattr(m, "data", bytes(m.data)[:10]), "expected at least"),
    (lambda m: m.fields.__setitem__(0, PointField(name="x", offset=0, datatype=42, count=1)), "unknown datatype"),
    (lambda m: m.fields.__setitem__(0, PointField(name="x", offset=0, datatype=PointField.UINT8, count=1)),
     "expected a float"),
    (lambda m: setattr(m, "fields", []), "no fields"),
])
def test_bad_clouds_are_named(mutate, reason):
    message = xyz_to_pointcloud2(np.zeros((4, 3), dtype=np.float32))
    mutate(message)
    with pytest.raises(ConversionError, match=reason):
        pointcloud2_to_xyz(message)


def test_empty_cloud():
    message = xyz_to_pointcloud2(np.zeros((0, 3), dtype=np.float32))
    assert pointcloud2_to_xyz(message).shape == (0, 3)


def test_camera_info_round_trip_and_zero_focal_length():
    intrinsics = CameraIntrinsics(640, 480, np.array([[500.0, 0, 320], [0, 510.0, 240], [0, 0, 1]]),
                                  np.zeros(5), "plumb_bob")
    back = camera_info_to_intrinsics(intrinsics_to_camera_info(intrinsics))
    assert (back.fx, back.fy, back.cx, back.cy) == (500.0, 510.0, 320.0, 240.0)
    with pytest.raises(ConversionError, match="focal length"):
        camera_info_to_intrinsics(CameraInfo(width=640, height=480))


def test_a_camera_info_opencv_could_not_use_is_refused_naming_the_field():
    intrinsics = CameraIntrinsics(640, 480, np.array([[500.0, 0, 320], [0, 510.0, 240], [0, 0, 1]]),
                                  np.zeros(5), "plumb_bob")
    for coefficients in (3, 100):
        message = intrinsics_to_camera_info(intrinsics)
        message.d = [0.01] * coefficients
        with pytest.raises(ConversionError, match=f"distortion D has {coefficients} coefficients"):
            camera_info_to_intrinsics(message)
    message = intrinsics_to_camera_info(intrinsics)
    message.d = [0.1, float("nan"), 0.0, 0.0, 0.0]
    with pytest.raises(ConversionError, match="non-finite"):
        camera_info_to_intrinsics(message)
    for coefficients in (0, 4, 5, 8, 12, 14):                     # every model OpenCV has
        message = intrinsics_to_camera_info(intrinsics)
        message.d = [0.0] * coefficients
        assert len(camera_info_to_intrinsics(message).distortion) == coefficients


_ENCODINGS = st.sampled_from(["rgb8", "mono8", "mono16", "32FC1", "bgra8"])


@settings(max_examples=60, deadline=None)
@given(encoding=_ENCODINGS, height=st.integers(1, 9), width=st.integers(1, 9), padding=st.integers(0, 7),
       big_endian=st.booleans(), data=st.data())
def test_image_decoding_property(encoding, height, width, padding, big_endian, data):
    from agg_ros.convert import IMAGE_ENCODINGS
    dtype, channels = IMAGE_ENCODINGS[encoding]
    shape = (height, width) if channels == 1 else (height, width, channels)
    array = data.draw(hnp.arrays(dtype, shape, elements=hnp.from_dtype(dtype, allow_nan=False)))
    wire = dtype.newbyteorder(">" if big_endian else "<")
    row = array.reshape(height, -1).astype(wire).view(np.uint8).reshape(height, -1)
    padded = np.concatenate([row, np.zeros((height, padding), np.uint8)], axis=1)
    message = Image(height=height, width=width, encoding=encoding, is_bigendian=int(big_endian),
                    step=padded.shape[1], data=padded.tobytes())
    np.testing.assert_array_equal(image_to_numpy(message), array)


@settings(max_examples=200, deadline=None)
@given(height=st.integers(0, 4), width=st.integers(0, 4), point_step=st.integers(0, 32),
       row_step=st.integers(0, 140), size=st.integers(0, 300), offset=st.integers(0, 40),
       datatype=st.integers(0, 10), count=st.integers(0, 3))
def test_cloud_parsing_never_crashes_on_garbage(height, width, point_step, row_step, size, offset, datatype, count):
    """Arbitrary headers give either points or ConversionError, never another exception."""
    fields = [PointField(name="x", offset=offset, datatype=datatype, count=count),
              PointField(name="y", offset=4, datatype=PointField.FLOAT32, count=1),
              PointField(name="z", offset=8, datatype=PointField.FLOAT32, count=1)]
    message = PointCloud2(height=height, width=width, fields=fields, point_step=point_step, row_step=row_step,
                          data=bytes(size))
    try:
        xyz = pointcloud2_to_xyz(message, skip_nans=False)
    except ConversionError:
        return
    assert xyz.shape == (height * width, 3)


@settings(max_examples=50, deadline=None)
@given(points=hnp.arrays(np.float32, st.tuples(st.integers(0, 40), st.just(3)),
                         elements=st.floats(-1e6, 1e6, width=32)))
def test_xyz_round_trip_property(points):
    np.testing.assert_array_equal(pointcloud2_to_xyz(xyz_to_pointcloud2(points)), points)


def test_structured_rejects_unsupported_dtypes():
    with pytest.raises(ConversionError, match="PointField cannot carry"):
        structured_to_pointcloud2(np.zeros(3, dtype=[("x", np.complex64)]))
