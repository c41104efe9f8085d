"""The stockpile_seg3d node replayed on a bag of bad clouds between good ones. Its replay of
the bundled LiDAR stockpile bag (the merged scan answered, rocks found against the bag's
per-point truth, a labelled cloud for viewing) is checked where that bag goes through the
whole LiDAR graph, test_shape_completion_node: one replay of the scan for both nodes."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
from agg_ros.convert import ns_to_stamp, pointcloud2_to_structured, stamp_to_ns
from agg_tools.bag import BagWriter, message_definition
from agg_tools.bag.qos import RELIABLE_VOLATILE
from agg_tools.testing import read_bag_messages

REPO = Path(__file__).resolve().parents[1]
LIDAR_BAG = REPO / "bags" / "sim_lidar_stockpile"
MERGED = "/lidar/merged/points"
# the node's line per answered cloud (not a diagnostic such as "cloud at ... ns: 12 finite points, fewer ...")
CLOUD_ANSWER = re.compile(r"cloud at \d+ ns: \d+ points, \d+ rocks")
OUTPUTS = ["/seg3d/instances", "/seg3d/labelled_cloud", "/diagnostics"]
WEIGHTS = {"weights": os.environ["AGG_TEST_POINTGROUP"]} if "AGG_TEST_POINTGROUP" in os.environ else {}


def _graph(**parameters):
    return {"name": "stockpile_seg3d_test", "nodes": [{
        "name": "stockpile_seg3d", "package": "agg_seg3d", "executable": "stockpile_seg3d", "namespace": "seg3d",
        "parameters": {"cloud_topic": MERGED, "queue_depth": 16, **WEIGHTS, **parameters}}]}


def _bad_clouds_bag(path: Path) -> Path:
    from agg_tools.testing.corpus import odd_clouds
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import PointCloud2, PointField

    good = read_bag_messages(LIDAR_BAG, [MERGED]).of(MERGED)[0]
    start = stamp_to_ns(good.header.stamp)
    data = bytes(good.data)

    def variant(kind: str, stamp: int) -> PointCloud2:
        header = type(good.header)(stamp=ns_to_stamp(stamp), frame_id=good.header.frame_id)
        cloud = PointCloud2(header=header, height=1, width=good.width, fields=list(good.fields), is_bigendian=False,
                            point_step=good.point_step, row_step=good.row_step, data=data, is_dense=True)
        if kind == "good":
            return cloud
        if kind == "nan points":
            points = np.frombuffer(data, np.uint8).reshape(good.width, good.point_step).copy()
            points[::7, 0:4] = np.frombuffer(np.float32(np.nan).tobytes(), np.uint8)
            points[1::11, 4:8] = np.frombuffer(np.float32(np.inf).tobytes(), np.uint8)
            cloud.data, cloud.is_dense = points.tobytes(), False
            return cloud
        if kind == "empty":
            cloud.width, cloud.row_step, cloud.data = 0, 0, b""
            return cloud
        if kind == "no z":
            cloud.fields = [f for f in good.fields if f.name != "z"]
            return cloud
        if kind == "int x":
            cloud.fields = [PointField(name=f.name, offset=f.offset, datatype=PointField.INT32 if f.name == "x"
                                       else f.datatype, count=f.count) for f in good.fields]
            return cloud
        if kind == "point step":
            cloud.point_step = 12          # shorter than its fields
            cloud.row_step = 12 * good.width
            return cloud
        if kind == "huge":
            cloud.width, cloud.row_step = 3_000_000, 3_000_000 * good.point_step
            return cloud
        raise ValueError(kind)

    def odd(kind: str, stamp: int) -> PointCloud2:
        return next(cloud for name, cloud, _ in odd_clouds(variant("good", stamp)) if name == kind)

    plan = ["good", "empty", "no z", "int x", "point step", "huge", "nan points", "far_points", "data_too_long",
            "duplicate", "earlier"]
    with BagWriter(path) as writer:
        writer.add_topic(MERGED, "sensor_msgs/msg/PointCloud2", message_definition("sensor_msgs/msg/PointCloud2"),
                         [RELIABLE_VOLATILE])
        stamp = start
        for number, kind in enumerate(plan):
            log_time = start + number * 500_000_000
            stamp = stamp if kind == "duplicate" else stamp - 200_000_000 if kind == "earlier" else log_time
            cloud = (odd(kind, stamp) if kind in ("far_points", "data_too_long")
                     else variant("good" if kind in ("duplicate", "earlier") else kind, stamp))
            writer.write(MERGED, log_time, serialize_message(cloud))
    return path


def test_bad_clouds_are_diagnosed_and_good_ones_answered(harness, tmp_path):
    bag = _bad_clouds_bag(tmp_path / "bad_clouds")
    recorded = harness.replay(bag, OUTPUTS, graph=_graph(max_points=1_000_000, point_budget=40_000),
                              ready_line="stockpile clouds on", settle_s=180.0,
                              answered=(CLOUD_ANSWER, 6))   # the last cloud of the bag is good
    start = stamp_to_ns(read_bag_messages(bag).of(MERGED)[0].header.stamp)
    arrays = recorded.of("/seg3d/instances")
    # good; NaN and inf points; points beyond the range; data to spare; a repeated stamp; an earlier one
    assert [(stamp_to_ns(a.header.stamp) - start) // 500_000_000 for a in arrays] == [0, 6, 7, 8, 8, 7]
    assert all(len(a.instances) > 0 for a in arrays)     # each still segmented
    problems = [s.message for s in recorded.statuses() if not s.name.endswith(": counters")]
    text = "\n".join(problems)
    assert any("empty cloud" in m for m in problems), text
    assert any("no field(s) z" in m for m in problems), text
    assert any("'x' is int32" in m for m in problems), text
    assert any("beyond point_step" in m for m in problems), text
    assert any("exceeds the cap" in m for m in problems), text
    assert any("not finite" in m for m in problems), text
    assert any("farther than max_range_m = 1000 m" in m for m in problems), text
    assert any("more than row_step*height" in m for m in problems), text
    assert any("repeats the previous one" in m for m in problems), text
    assert any("out of order" in m for m in problems), text
    assert any("over the budget of 40000: voxel-thinned" in m for m in problems), text
    labelled = pointcloud2_to_structured(recorded.of("/seg3d/labelled_cloud")[1])
    assert np.isfinite(np.stack([labelled[a] for a in "xyz"])).all()
    counters = recorded.counters()
    assert counters["received"] == 11 and counters["answered"] == 6 and counters["diagnosed"] == 5, counters
