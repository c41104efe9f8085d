"""Field files into bags the graphs answer: point clouds (PLY, PCD, LAS, LAZ) with `agg bag
from-clouds`, one per file or per scanner with its pose, and UAV photo folders with EXIF GPS
with `agg bag from-images --compressed`."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from agg_core.errors import ExitCode
from agg_tools.testing import read_bag_messages

REPO = Path(__file__).resolve().parents[1]
LIDAR_BAG = REPO / "bags" / "sim_lidar_stockpile"
UAV_BAG = REPO / "bags" / "sim_uav_orbit"


def _write_open3d(path: Path, xyz: np.ndarray, rgb: np.ndarray | None = None, intensity=None) -> None:
    import open3d as o3d

    cloud = o3d.t.geometry.PointCloud()
    cloud.point.positions = o3d.core.Tensor(xyz.astype(np.float32))
    if rgb is not None:
        cloud.point.colors = o3d.core.Tensor(rgb.astype(np.float32) / 255.0)
    if intensity is not None:
        cloud.point.intensity = o3d.core.Tensor(intensity.astype(np.float32)[:, None])
    assert o3d.t.io.write_point_cloud(str(path), cloud)


def _write_las(path: Path, xyz: np.ndarray, rgb: np.ndarray) -> None:
    import laspy

    header = laspy.LasHeader(point_format=3, version="1.2")
    header.offsets = np.floor(xyz.min(axis=0))
    header.scales = np.array([0.001, 0.001, 0.001])
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    las.red, las.green, las.blue = (rgb.astype(np.uint16) * 257).T
    las.intensity = np.arange(len(xyz), dtype=np.uint16)
    las.write(str(path))


def test_ply_pcd_las_and_laz_become_one_cloud_each_with_their_fields(harness, tmp_path):
    from agg_ros.convert import pointcloud2_to_structured

    rng = np.random.default_rng(0)
    xyz = rng.uniform(-1, 1, size=(500, 3))
    rgb = rng.integers(0, 256, size=(500, 3))
    folder = tmp_path / "scans"
    folder.mkdir()
    _write_open3d(folder / "scan_1.ply", xyz, rgb)
    _write_open3d(folder / "scan_2.pcd", xyz + 1, intensity=np.arange(500))
    _write_las(folder / "scan_3.las", xyz + 2, rgb)
    _write_las(folder / "scan_10.laz", xyz + 3, rgb)
    (folder / "notes.txt").write_text("not a cloud")
    code, output = harness.run_agg("bag", "from-clouds", str(folder), "--out", str(tmp_path / "bag"))
    assert code == 0, output
    assert "4 clouds, 2,000 points" in output
    clouds = read_bag_messages(tmp_path / "bag").of("/lidar/points")
    assert [c.header.frame_id for c in clouds] == ["map"] * 4
    stamps = [c.header.stamp.sec * 10**9 + c.header.stamp.nanosec for c in clouds]
    assert np.diff(stamps).tolist() == [1_000_000_000] * 3
    points = [pointcloud2_to_structured(c) for c in clouds]
    for offset, cloud in zip((0, 1, 2, 3), points):          # natural order: scan_1, 2, 3, 10
        got = np.stack([cloud[a] for a in "xyz"], axis=1)
        assert np.abs(got - (xyz + offset)).max() < 2e-3      # float32 and the LAS 1 mm scale
    unpacked = lambda packed: np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=1)  # noqa: E731
    assert (unpacked(points[0]["rgb"]) == rgb).all() and (unpacked(points[2]["rgb"]) == rgb).all()
    assert points[1]["intensity"].tolist() == list(range(500))
    assert "intensity" in points[3].dtype.names


def test_survey_coordinates_are_shifted_near_zero_and_the_shift_kept_on_tf_static(harness, tmp_path):
    from agg_core.frames import transform_points
    from agg_ros.convert import pointcloud2_to_xyz
    from test_frames import _bag_transforms

    rng = np.random.default_rng(1)
    utm = rng.uniform(0, 20, size=(300, 3)) + [412_345.0, 4_512_345.0, 210.0]
    _write_las(tmp_path / "pile.laz", utm, rng.integers(0, 256, size=(300, 3)))
    code, output = harness.run_agg("bag", "from-clouds", str(tmp_path / "pile.laz"), "--out", str(tmp_path / "bag"))
    assert code == 0, output
    assert "shifted by -(412300, 4512300, 200) m" in output
    [cloud] = read_bag_messages(tmp_path / "bag").of("/lidar/points")
    local = pointcloud2_to_xyz(cloud)
    assert np.abs(local).max() < 100                          # centimetres kept in float32
    back = transform_points(_bag_transforms(tmp_path / "bag").lookup("utm", "map"), local)
    assert np.abs(back - utm).max() < 2e-3


@pytest.mark.slow
def test_scanner_files_with_their_poses_are_merged_into_map_as_the_rig_bag(harness, tmp_path):
    """The bundled rig's 15 scanner clouds as PLY files in their own frames, their poses as a
    YAML: the bag from-clouds writes is merged by cloud_merge into the rig's map cloud."""
    import yaml
    from agg_ros.convert import pointcloud2_to_structured, pointcloud2_to_xyz
    from scipy.spatial.transform import Rotation
    from test_frames import SCANNERS, _bag_transforms

    tree = _bag_transforms(LIDAR_BAG)
    recorded = read_bag_messages(LIDAR_BAG, SCANNERS)
    folder = tmp_path / "rig"
    folder.mkdir()
    poses = {}
    for index, topic in enumerate(SCANNERS):
        _write_open3d(folder / f"lidar_{index:02d}.ply", pointcloud2_to_xyz(recorded.of(topic)[0]).astype(np.float64))
        pose = tree.lookup("map", f"lidar_{index:02d}")
        poses[f"lidar_{index:02d}"] = {"translation": pose[:3, 3].tolist(),
                                       "rotation": Rotation.from_matrix(pose[:3, :3]).as_quat().tolist()}
    (tmp_path / "poses.yaml").write_text(yaml.safe_dump({"scanners": poses}))
    code, output = harness.run_agg("bag", "from-clouds", str(folder), "--per-scanner", "--poses",
                                   str(tmp_path / "poses.yaml"), "--out", str(tmp_path / "bag"))
    assert code == 0, output
    assert "15 scanner poses on /tf_static" in output
    scanners = [f"/lidar/lidar_{i:02d}/points" for i in range(15)]
    graph = {"nodes": [{"name": "cloud_merge", "package": "agg_seg3d", "executable": "cloud_merge", "namespace": "lidar",
                        "parameters": {"input_topics": scanners, "output_topic": "/lidar/map/points"}}]}
    merged = harness.replay(tmp_path / "bag", ["/lidar/map/points"], graph=graph, ready_line="merging 15",
                            settle_s=60.0, answered=(re.compile(r"scan at \d+ ns: 15 clouds"), 1)).of("/lidar/map/points")
    truth = pointcloud2_to_structured(read_bag_messages(LIDAR_BAG, ["/lidar/merged/points"]).of("/lidar/merged/points")[0])
    got = pointcloud2_to_structured(merged[0])
    assert len(got) == len(truth)
    assert np.abs(np.stack([got[a] - truth[a] for a in "xyz"])).max() < 1e-4
    # every point carries its scanner's origin in map (the viewpoint pile_volume's surface reads)
    origins = np.array([poses[f"lidar_{i:02d}"]["translation"] for i in range(15)])
    viewpoints = np.stack([got[f"vp_{a}"] for a in "xyz"], axis=1)
    assert np.abs(viewpoints - origins[got["sensor"]]).max() < 1e-5


@pytest.mark.parametrize("files, args, reason", [
    ({"a.xyz": b"1 2 3"}, [], "no point cloud files"),
    ({"a.ply": b"ply\nformat nonsense\n"}, [], "no points read"),
    ({"a.las": b"LASF but not really"}, [], "not a LAS/LAZ file laspy can read"),
    ({"a.ply": None}, ["--poses", "poses.yaml"], "--poses gives scanner poses: use it with --per-scanner"),
    ({"a.ply": None}, ["--per-scanner", "--poses", "poses.yaml"], "--poses has no pose for a"),
])
def test_bad_cloud_files_are_named_and_nothing_is_written(harness, tmp_path, files, args, reason):
    folder = tmp_path / "in"
    folder.mkdir()
    for name, content in files.items():
        if content is None:
            _write_open3d(folder / name, np.zeros((3, 3)) + np.arange(3)[:, None])
        else:
            (folder / name).write_bytes(content)
    (tmp_path / "poses.yaml").write_text("scanners: {b: {translation: [0, 0, 0], rotation: [0, 0, 0, 1]}}\n")
    args = [str(tmp_path / a) if a == "poses.yaml" else a for a in args]
    code, output = harness.run_agg("bag", "from-clouds", str(folder), *args, "--out", str(tmp_path / "bag"))
    assert code == ExitCode.USAGE, output
    assert reason in output and "Traceback" not in output
    assert not (tmp_path / "bag").exists()


def _gps_rational(value: float):
    degrees = int(value)
    minutes = int((value - degrees) * 60)
    seconds = round(((value - degrees) * 60 - minutes) * 60, 4)
    return (degrees, minutes, seconds)


def test_a_uav_photo_folder_with_exif_gps_becomes_the_bag_the_uav_graph_reads(harness, tmp_path):
    """The orbit's own JPEG frames as a UAV's photo folder (EXIF focal plane and GPS): the bag
    carries them as they are on the topics graphs/uav_stockpile.yaml reads, so the graph
    answers it as it answers the bundled orbit, with a NavSatFix per photo."""
    from PIL import Image
    from PIL.TiffImagePlugin import IFDRational

    recorded = read_bag_messages(UAV_BAG, ["/uav/camera/image_raw/compressed", "/uav/camera/camera_info"])
    images = recorded.of("/uav/camera/image_raw/compressed")[:4]
    info = recorded.of("/uav/camera/camera_info")[0]
    folder = tmp_path / "flight"
    folder.mkdir()
    for index, message in enumerate(images):
        path = folder / f"DJI_{index + 1:04d}.JPG"
        path.write_bytes(bytes(message.data))
        with Image.open(path) as image:
            exif = image.getexif()
            tags = exif.get_ifd(0x8769)
            # a focal plane resolution that gives the orbit camera's fx: fx px = f mm * px/mm
            tags[0x920A] = IFDRational(int(info.k[0] * 10), 1000)       # f = fx / 100 mm
            tags[0xA20E] = tags[0xA20F] = IFDRational(100, 1)           # 100 px per mm ...
            tags[0xA210] = 4                                            # ... in mm
            tags[0x9003] = f"2024:05:01 10:00:{index:02d}"
            gps = exif.get_ifd(0x8825)
            gps[1], gps[2] = "N", tuple(IFDRational(round(v * 10000), 10000) for v in _gps_rational(40.1 + index * 1e-5))
            gps[3], gps[4] = "W", tuple(IFDRational(round(v * 10000), 10000) for v in _gps_rational(88.2))
            gps[5], gps[6] = b"\x00", IFDRational(2501, 10)
        # the EXIF rewritten beside the same JPEG data: write it with Pillow's own JPEG writer
        # would re-encode, so splice the new EXIF into the original file's bytes
        _splice_exif(path, exif.tobytes())
    code, output = harness.run_agg("bag", "from-images", str(folder), "--compressed", "--camera", "/uav/camera",
                                   "--order", "exif-time", "--out", str(tmp_path / "bag"))
    assert code == 0, output
    assert "GPS: 4 of 4 photos located, NavSatFix on /uav/gps/fix" in output
    bag = read_bag_messages(tmp_path / "bag")
    written = bag.of("/uav/camera/image_raw/compressed")
    assert [m.format for m in written] == ["jpeg"] * 4
    fixes = bag.of("/uav/gps/fix")
    assert fixes[0].latitude == pytest.approx(40.1, abs=1e-6) and fixes[0].longitude == pytest.approx(-88.2, abs=1e-6)
    assert fixes[3].latitude - fixes[0].latitude == pytest.approx(3e-5, abs=1e-6)
    assert fixes[0].altitude == pytest.approx(250.1)
    infos = bag.of("/uav/camera/camera_info")
    assert infos[0].k[0] == pytest.approx(info.k[0], rel=1e-3) and infos[0].width == info.width
    # the image data is the photo's JPEG data as the UAV streamed it (the EXIF block aside)
    from agg_ros.convert import compressed_image_to_rgb

    for original, copy in zip(images, written):
        assert np.array_equal(compressed_image_to_rgb(original), compressed_image_to_rgb(copy))


def _splice_exif(path: Path, exif: bytes) -> None:
    """Put an APP1 EXIF segment right after the JPEG's SOI marker (any old one dropped)."""
    data = path.read_bytes()
    assert data[:2] == b"\xff\xd8"
    position, kept = 2, []
    while data[position] == 0xFF and data[position + 1] in range(0xE0, 0xF0):
        length = int.from_bytes(data[position + 2:position + 4], "big")
        if data[position + 1] != 0xE1:
            kept.append(data[position:position + 2 + length])
        position += 2 + length
    payload = b"Exif\x00\x00" + exif
    segment = b"\xff\xe1" + (len(payload) + 2).to_bytes(2, "big") + payload
    path.write_bytes(b"\xff\xd8" + b"".join(kept) + segment + data[position:])
