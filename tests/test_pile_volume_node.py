"""The pile_volume node on a replayed bag: a cone of known volume on the ground is measured
within 2% with its mass from Gs and porosity; a cloud with no volume to measure is answered
with ok false and the reason; a cloud without x, y, z is refused; the node serves on."""

from __future__ import annotations

import re

import numpy as np
import pytest
from agg_core.errors import ExitCode

CONE_M3 = np.pi * 1.0**2 * 0.5 / 3          # radius 1 m, height 0.5 m


def _cone(seed: int, points: int = 120_000) -> np.ndarray:
    rng = np.random.default_rng(seed)
    ground = rng.uniform(-1.5, 1.5, (points, 2))
    radius = np.linalg.norm(ground, axis=1)
    return np.column_stack([ground, np.clip(0.5 * (1 - radius), 0, None) + rng.normal(0, 0.002, points)])


def test_pile_volume_measures_each_cloud_and_answers_the_ones_it_cannot(harness, tmp_path):
    from agg_ros.convert import make_header, structured_to_pointcloud2, xyz_to_pointcloud2
    from agg_tools.bag import BagWriter, message_definition
    from agg_tools.bag.qos import RELIABLE_VOLATILE
    from rclpy.serialization import serialize_message

    start = 1_000_000_000
    no_xyz = np.zeros(200, dtype=[("intensity", np.float32)])
    clouds = [xyz_to_pointcloud2(_cone(0).astype(np.float32), make_header("map", start)),
              xyz_to_pointcloud2(np.random.default_rng(1).uniform(0, 1, (50, 3)).astype(np.float32),
                                 make_header("map", start + 10**9)),            # too few points for a pile
              structured_to_pointcloud2(no_xyz, make_header("map", start + 2 * 10**9)),
              xyz_to_pointcloud2(_cone(2).astype(np.float32), make_header("map", start + 3 * 10**9))]
    bag = tmp_path / "clouds"
    with BagWriter(bag) as writer:
        writer.add_topic("/lidar/map/points", "sensor_msgs/msg/PointCloud2",
                         message_definition("sensor_msgs/msg/PointCloud2"), [RELIABLE_VOLATILE])
        for cloud in clouds:
            stamp = cloud.header.stamp.sec * 10**9 + cloud.header.stamp.nanosec
            writer.write("/lidar/map/points", stamp, serialize_message(cloud))
    graph = {"nodes": [{"name": "pile_volume", "package": "agg_complete", "executable": "pile_volume",
                        "namespace": "pile", "parameters": {"cloud_topic": "/lidar/map/points", "cell_m": 0.02,
                                                            "specific_gravity": 2.65, "porosity": 0.4}}]}
    recorded = harness.replay(bag, ["/pile/volume", "/diagnostics"], graph=graph, ready_line="pile volume of",
                              settle_s=120.0, answered=(re.compile(r"cloud at \d+ ns: (\d|no volume)"), 3))
    volumes = recorded.of("/pile/volume")
    assert [v.ok for v in volumes] == [True, False, True]
    for volume in (volumes[0], volumes[2]):
        assert volume.volume_m3 == pytest.approx(CONE_M3, rel=0.02)
        assert volume.max_height_m == pytest.approx(0.5, abs=0.02)
        assert volume.bulk_density_kg_m3 == pytest.approx(2650 * 0.6)
        assert volume.mass_kg == pytest.approx(volume.volume_m3 * 2650 * 0.6)
        assert volume.base == "plane" and volume.cell_m == 0.02 and volume.header.frame_id == "map"
    assert "100" in volumes[1].message and np.isnan(volumes[1].volume_m3)
    messages = [s.message for s in recorded.statuses()]
    assert any("no volume" in m for m in messages), messages
    assert any("refused" in m and "x" in m for m in messages), messages
    # the report of the run gives the last volume, in SI and US units
    code, output = harness.run_agg("report", str(recorded.path), "--out", str(tmp_path / "report"), "--units", "us")
    assert code == 0, output
    cubic_yards = volumes[2].volume_m3 / 0.764554857984
    assert f"bulk volume {cubic_yards:.4g} yd^3 above the plane base" in output, output
    assert "US tons at a bulk density of 1590 kg/m^3" in output
    assert "Stockpile volume" in (tmp_path / "report" / "index.html").read_text()
    # a specification needs measured rocks: asked of a bag with volumes only, it is refused with
    # the reason, not silently left out of the report
    code, output = harness.run_agg("report", str(recorded.path), "--out", str(tmp_path / "spec"), "--spec", "FP14-3")
    assert code == ExitCode.USAGE and "--spec needs measured rocks" in output, output
    assert not (tmp_path / "spec" / "index.html").exists()


def test_pile_volume_of_each_scanners_surface_needs_the_merged_clouds_viewpoints(harness, tmp_path):
    """cell_height surface: a merged LiDAR cloud with its points' scanner origins (vp_x, vp_y,
    vp_z, as cloud_merge publishes them) is measured within 2% of the true 2.5D volume; one
    without them is refused with the reason, and the node serves the next."""
    from agg_ros.convert import make_header, structured_to_pointcloud2, xyz_to_pointcloud2
    from agg_tools.bag import BagWriter, message_definition
    from agg_tools.bag.qos import RELIABLE_VOLATILE
    from rclpy.serialization import serialize_message
    from test_volume import _scanned_ball_and_block

    xyz, viewpoints, true_m3 = _scanned_ball_and_block(np.random.default_rng(3))
    points = np.zeros(len(xyz), [(n, np.float32) for n in ("x", "y", "z", "vp_x", "vp_y", "vp_z")])
    for column, name in enumerate("xyz"):
        points[name], points[f"vp_{name}"] = xyz[:, column], viewpoints[:, column]
    start = 1_000_000_000
    clouds = [xyz_to_pointcloud2(xyz.astype(np.float32), make_header("map", start)),           # no viewpoints
              structured_to_pointcloud2(points, make_header("map", start + 10**9))]
    bag = tmp_path / "scans"
    with BagWriter(bag) as writer:
        writer.add_topic("/lidar/map/points", "sensor_msgs/msg/PointCloud2",
                         message_definition("sensor_msgs/msg/PointCloud2"), [RELIABLE_VOLATILE])
        for cloud in clouds:
            writer.write("/lidar/map/points", cloud.header.stamp.sec * 10**9, serialize_message(cloud))
    graph = {"nodes": [{"name": "pile_volume", "package": "agg_complete", "executable": "pile_volume",
                        "namespace": "pile", "parameters": {"cloud_topic": "/lidar/map/points", "cell_height": "surface",
                                                            "polygon_xy": [-0.6, -0.6, 0.6, -0.6, 0.6, 0.6, -0.6, 0.6]}}]}
    recorded = harness.replay(bag, ["/pile/volume", "/diagnostics"], graph=graph, ready_line="pile volume of",
                              settle_s=120.0, answered=(re.compile(r"cloud at \d+ ns: \d"), 1))
    volumes = recorded.of("/pile/volume")
    assert len(volumes) == 1 and volumes[0].ok, volumes
    assert volumes[0].volume_m3 == pytest.approx(true_m3, rel=0.02)
    assert volumes[0].cell_height == "surface"
    messages = [s.message for s in recorded.statuses()]
    assert any("refused" in m and "vp_x, vp_y, vp_z" in m for m in messages), messages
