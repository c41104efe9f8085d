"""Property-based fuzzing of the parsing code every node runs on its input: whatever arrives,
the result is a value or the module's own error, never a crash."""

from __future__ import annotations

import numpy as np
from agg_core.errors import AggError
from agg_core.sync import StampPairer
from agg_recon3d.core.three_view import ThreeViewError, design_matrix
from agg_ros.convert import ConversionError, camera_info_to_intrinsics, image_to_numpy
from agg_segment2d.core.colour import ColourSegmentationError, segment_colour
from hypothesis import given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import CameraInfo, Image

ENCODINGS = st.sampled_from(["rgb8", "bgr8", "mono8", "mono16", "rgba8", "32FC1", "16UC3", "yuv422", "", "weird", "8UC1"])


@settings(max_examples=300, deadline=None)
@given(encoding=ENCODINGS, height=st.integers(0, 70_000), width=st.integers(0, 70_000), step=st.integers(0, 300),
       size=st.integers(0, 600), big_endian=st.booleans())
def test_image_headers_that_lie_are_refused(encoding, height, width, step, size, big_endian):
    message = Image(height=height, width=width, encoding=encoding, step=step, is_bigendian=big_endian,
                    data=bytes(size))
    try:
        array = image_to_numpy(message, max_pixels=10_000_000)
    except ConversionError:
        return
    assert array.shape[:2] == (height, width)


@settings(max_examples=200, deadline=None)
@given(k=st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 5).map(float)),
                  min_size=9, max_size=9),
       width=st.integers(0, 5000), height=st.integers(0, 5000))
def test_camera_info_is_validated(k, width, height):
    message = CameraInfo(width=width, height=height, k=k)
    try:
        intrinsics = camera_info_to_intrinsics(message)
    except ConversionError:
        return
    assert intrinsics.fx > 0 and intrinsics.fy > 0 and np.isfinite(intrinsics.k).all()


@settings(max_examples=200, deadline=None)
@given(frames=st.lists(st.tuples(st.sampled_from(["top", "front", "side"]), st.integers(0, 3_000)), max_size=60),
       tolerance=st.integers(0, 50), timeout=st.integers(1, 500))
def test_pairer_accounts_for_every_frame(frames, tolerance, timeout):
    """Every frame ends exactly once: in a complete group, an expired one, late or duplicate."""
    pairer = StampPairer(["top", "front", "side"], tolerance, timeout)
    placed = []
    for index, (stream, stamp) in enumerate(frames):
        events = pairer.add(stream, stamp, index)
        placed += _items(events)
    placed += _items(pairer.flush())
    assert sorted(placed) == list(range(len(frames)))


def _items(events) -> list[int]:
    items = [item for group in events.complete + events.expired for _, item in group.frames.values()]
    for group in events.complete:
        assert sorted(group.frames) == ["front", "side", "top"]
    return items + [item for _, _, item in events.late + events.duplicate]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), height=st.integers(1, 64), width=st.integers(1, 64),
       kind=st.sampled_from(["noise", "flat", "blob"]))
def test_colour_segmentation_on_any_image(seed, height, width, kind):
    rng = np.random.default_rng(seed)
    if kind == "noise":
        image = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
    else:
        image = np.zeros((height, width, 3), np.uint8) + rng.integers(0, 256, size=3, dtype=np.uint8)
        if kind == "blob":
            image[height // 4: 3 * height // 4 + 1, width // 4: 3 * width // 4 + 1] = rng.integers(0, 256, size=3)
    try:
        result = segment_colour(image)
    except ColourSegmentationError:
        return
    assert result.labels.shape == (height, width)
    assert set(np.unique(result.labels)) <= {0, *(r.label for r in result.regions)}


@given(layout=st.dictionaries(st.sampled_from(["top", "front", "side", "x"]),
                              st.tuples(st.text(max_size=3), st.sampled_from(["+x", "-y", "+z", "x", "-q", ""])),
                              max_size=4))
def test_view_layouts_are_validated(layout):
    try:
        matrix = design_matrix(layout)
    except ThreeViewError as error:
        assert isinstance(error, AggError)
        return
    assert matrix.shape == (2 * len(layout), 3) and (matrix.sum(axis=0) == 2).all()


@settings(max_examples=40, deadline=None)
@given(points=st.integers(0, 400), scale=st.sampled_from([0.0, 1e-4, 0.05, 1.0, 1e4]),
       offset=st.sampled_from([0.0, 5e6]), bad=st.sampled_from([0.0, 0.1, 1.0]), flat=st.booleans(),
       ground=st.booleans(), thin=st.booleans(), seed=st.integers(0, 2**16))
def test_stockpile_clouds_of_any_shape_are_segmented_or_diagnosed(points, scale, offset, bad, flat, ground, thin, seed):
    from agg_seg3d.core.geometric import GeometricSegmenter
    from agg_seg3d.core.stockpile_cloud import CloudConfig, segment_cloud
    from agg_seg3d.models.registry import make_segmenter

    rng = np.random.default_rng(seed)
    xyz = offset + scale * rng.normal(size=(points, 3))
    if flat:
        xyz[:, 2] = offset
    xyz[rng.uniform(size=points) < bad] = rng.choice([np.nan, np.inf, -np.inf])
    config = CloudConfig(remove_ground=ground, density_per_m2=25_000 if thin else 0.0)
    for segmenter in (GeometricSegmenter(), _POINTGROUP.setdefault("model", make_segmenter("pointgroup"))):
        result = segment_cloud(xyz, segmenter, config)
        assert result.labels.shape == (points,)
        assert not (result.labels[~np.isfinite(xyz).all(axis=1)] > 0).any()
        for rock in result.instances:
            assert np.all(result.labels[rock.point_indices] == rock.id) and np.isfinite(rock.size_m).all()


_POINTGROUP: dict = {}
