"""Stockpile bulk volume (agg_core.volume, `agg volume`, `agg eval volume`): a cone of known
volume on the ground within 2% on every base, in SI and US units with its tonnage; a cloud
taken from the stored true surface of the bundled orbit against that surface; bad input named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from agg_core.errors import ExitCode
from agg_core.volume import bulk_density, pile_volume

REPO = Path(__file__).resolve().parents[1]
CONE_M3 = np.pi * 1.0**2 * 0.5 / 3          # radius 1 m, height 0.5 m


def _cone(rng, noise_m=0.002, points=200_000):
    ground = rng.uniform(-1.5, 1.5, (points, 2))
    radius = np.linalg.norm(ground, axis=1)
    return np.column_stack([ground, np.clip(0.5 * (1 - radius), 0, None) + rng.normal(0, noise_m, points)])


@pytest.mark.parametrize("base, polygon", [("plane", None), ("lowest", None),
                                           ("polygon", [(-1.2, -1.2), (1.2, -1.2), (1.2, 1.2), (-1.2, 1.2)])])
def test_a_cone_on_the_ground_within_two_percent(base, polygon):
    result = pile_volume(_cone(np.random.default_rng(0)), base=base, polygon_xy=polygon, cell_m=0.02)
    assert result.volume_m3 == pytest.approx(CONE_M3, rel=0.02)
    assert result.max_height_m == pytest.approx(0.5, abs=0.02)


def test_a_polygon_base_interpolates_the_cells_no_scanner_saw():
    """A shadow behind the pile that reaches the polygon's edge (a 30-degree wedge without
    points, 8% of the cone) is no hole in the surface, yet inside the polygon it is the pile's:
    it is interpolated from the cells around it, not left out."""
    xyz = _cone(np.random.default_rng(5))
    wedge = np.abs(np.arctan2(xyz[:, 1], xyz[:, 0])) < np.radians(15)
    square = [(-1.2, -1.2), (1.2, -1.2), (1.2, 1.2), (-1.2, 1.2)]
    result = pile_volume(xyz[~wedge], base="polygon", polygon_xy=square, cell_m=0.02)
    assert result.volume_m3 == pytest.approx(CONE_M3, rel=0.02)
    assert result.filled_cells > 0.05 * np.pi * 1.2**2 / 0.02**2


@pytest.mark.parametrize("base", ["plane", "lowest"])
def test_a_polygon_bounds_the_volume_on_a_fitted_base(base):
    """With a ground-fitted base a polygon is the surveyed area: half the cone, cut by a
    rectangle through its apex, is half the volume (a scan's edge holds only the sides of the
    rocks lying across it, which no grid can measure)."""
    half = [(-1.5, -1.5), (0.0, -1.5), (0.0, 1.5), (-1.5, 1.5)]
    result = pile_volume(_cone(np.random.default_rng(1)), base=base, polygon_xy=half, cell_m=0.02)
    assert result.volume_m3 == pytest.approx(CONE_M3 / 2, rel=0.03)
    assert result.points < 0.6 * 200_000


def test_a_plane_base_finds_the_ground_under_a_pile_that_hides_most_of_it():
    """A pile of large rocks whose flat tops hold more points than the ground around it (here
    a 2 m square block 0.2 m high, 80% of the points): the dominant plane is the tops, and the
    base is the lower parallel plane beneath them, the ground."""
    rng = np.random.default_rng(6)
    top = np.column_stack([rng.uniform(-1, 1, (80_000, 2)), np.full(80_000, 0.2)])
    ground = rng.uniform(-1.3, 1.3, (60_000, 2))
    ground = ground[np.abs(ground).max(axis=1) > 1.0][:20_000]
    xyz = np.concatenate([top, np.column_stack([ground, np.zeros(len(ground))])])
    xyz[:, 2] += rng.normal(0, 0.002, len(xyz))
    result = pile_volume(xyz, base="plane", cell_m=0.02)
    assert abs(result.plane[3]) < 0.01                          # through z = 0, not the tops at 0.2 m
    assert result.volume_m3 == pytest.approx(2.0 * 2.0 * 0.2, rel=0.03)


def test_a_tilted_scan_and_the_cell_height_choices():
    xyz = _cone(np.random.default_rng(1))
    tilt = np.array([[1, 0, 0], [0, np.cos(0.1), -np.sin(0.1)], [0, np.sin(0.1), np.cos(0.1)]])
    assert pile_volume(xyz @ tilt.T, cell_m=0.02).volume_m3 == pytest.approx(CONE_M3, rel=0.02)
    for cell_height in ("mean", "max"):
        assert pile_volume(xyz, cell_m=0.02, cell_height=cell_height).volume_m3 == pytest.approx(CONE_M3, rel=0.03)
    assert bulk_density(specific_gravity=2.65, porosity=0.4) == pytest.approx(1590.0)


def _scanned_ball_and_block(rng):
    """A ball (r 0.1 m) resting on the ground and a block (0.3 x 0.2 x 0.08 m), scanned by six
    LiDARs around them and one above (rays to a 1 cm ground grid, 2 mm range noise, Open3D
    raycasting as agg_capture's rig): (points, each point's scanner position, true 2.5D volume)."""
    import open3d as o3d

    ground = o3d.geometry.TriangleMesh.create_box(1.6, 1.6, 0.01).translate((-0.8, -0.8, -0.01))
    block = o3d.geometry.TriangleMesh.create_box(0.3, 0.2, 0.08).translate((0.1, -0.25, 0.0))
    ball = o3d.geometry.TriangleMesh.create_sphere(0.1, resolution=60).translate((-0.2, 0.15, 0.1))
    scene = o3d.t.geometry.RaycastingScene()
    for mesh in (ground, block, ball):
        scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    angles = np.arange(6) * np.pi / 3
    scanners = np.vstack([np.column_stack([np.cos(angles), np.sin(angles), np.ones(6)]), [[0.0, 0.0, 1.5]]])
    axis = np.arange(-0.6, 0.6 + 1e-9, 0.01)
    targets = np.stack(np.meshgrid(axis, axis), axis=-1).reshape(-1, 2)
    points, viewpoints = [], []
    for scanner in scanners:
        directions = np.column_stack([targets, np.zeros(len(targets))]) - scanner
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        rays = np.column_stack([np.broadcast_to(scanner, directions.shape), directions]).astype(np.float32)
        t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
        hit = np.isfinite(t)
        t = t[hit] + rng.normal(0, 0.002, hit.sum())
        points.append(scanner + directions[hit] * t[:, None])
        viewpoints.append(np.broadcast_to(scanner, (hit.sum(), 3)))
    # the ball's upper half and the column under it: r^2 pi r + 2/3 pi r^3
    true_m3 = 0.3 * 0.2 * 0.08 + 5 / 3 * np.pi * 0.1**3
    return np.concatenate(points), np.concatenate(viewpoints), true_m3


def test_the_scanned_surface_height_sees_the_tops_the_side_scanners_flanks_pull_down(monkeypatch):
    """A side scanner's returns from the ball's flank lie under its top in the same cells: the
    cells' median and mean come out low; the scanners' own surfaces, the triangles another
    scanner saw through dropped and the agreeing ones averaged, do not (and the ground's range
    noise does not lift them)."""
    import agg_core.volume as volume_module

    xyz, viewpoints, true_m3 = _scanned_ball_and_block(np.random.default_rng(3))
    square = [(-0.6, -0.6), (0.6, -0.6), (0.6, 0.6), (-0.6, 0.6)]
    surface = pile_volume(xyz, polygon_xy=square, cell_height="surface", viewpoints=viewpoints)
    assert surface.volume_m3 == pytest.approx(true_m3, rel=0.02)
    assert surface.max_height_m == pytest.approx(0.2, abs=0.005)
    median = pile_volume(xyz, polygon_xy=square, cell_height="median")
    assert abs(surface.volume_m3 / true_m3 - 1) < abs(median.volume_m3 / true_m3 - 1)
    # a survey's grid is cast a block of rows at a time: the same heights
    monkeypatch.setattr(volume_module, "SURFACE_SAMPLES_PER_BLOCK", 3000)
    blocked = pile_volume(xyz, polygon_xy=square, cell_height="surface", viewpoints=viewpoints)
    np.testing.assert_array_equal(blocked.heights, surface.heights)
    with pytest.raises(ValueError, match="needs each point's scanner position"):
        pile_volume(xyz, polygon_xy=square, cell_height="surface")
    with pytest.raises(ValueError, match="one .x, y, z. per point"):
        pile_volume(xyz, polygon_xy=square, cell_height="surface", viewpoints=viewpoints[:10])
    # the settings are the caller's: triangles shorter than the rays' spacing leave the top unseen
    from agg_core.volume import SurfaceSettings

    short = pile_volume(xyz, polygon_xy=square, cell_height="surface", viewpoints=viewpoints,
                        surface=SurfaceSettings(max_edge_m=0.002))
    assert abs(short.volume_m3 / true_m3 - 1) > 0.05
    for bad in ({"max_edge_m": 0.0}, {"layer_gap_m": -0.01}, {"free_space_margin_m": float("nan")}):
        with pytest.raises(ValueError, match=f"surface {next(iter(bad))}"):
            SurfaceSettings(**bad)
    moving = viewpoints + np.random.default_rng(0).normal(0, 0.01, viewpoints.shape)
    with pytest.raises(ValueError, match="fixed scanner positions"):
        pile_volume(xyz, polygon_xy=square, cell_height="surface", viewpoints=moving)


def test_agg_volume_of_a_rigs_scanner_files_merges_them_with_their_poses(harness, tmp_path):
    """Each scanner's cloud in its own frame as a PLY file, their poses as a YAML: `agg bag
    from-clouds --per-scanner` makes the rig's bag, and `agg volume` on it merges the scanners
    into map with each point's scanner origin, so the surface cell height reads them; a cloud
    file has none, and says so."""
    import open3d as o3d
    import yaml

    xyz, viewpoints, true_m3 = _scanned_ball_and_block(np.random.default_rng(3))
    folder = tmp_path / "rig"
    folder.mkdir()
    poses = {}
    for index, origin in enumerate(np.unique(viewpoints, axis=0)):
        own = (viewpoints == origin).all(axis=1)
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz[own] - origin))   # in the scanner's frame
        o3d.io.write_point_cloud(str(folder / f"scanner_{index}.ply"), cloud)
        poses[f"scanner_{index}"] = {"translation": origin.tolist(), "rotation": [0.0, 0.0, 0.0, 1.0]}
    (tmp_path / "poses.yaml").write_text(yaml.safe_dump({"scanners": poses}))
    code, output = harness.run_agg("bag", "from-clouds", str(folder), "--per-scanner", "--poses",
                                   str(tmp_path / "poses.yaml"), "--out", str(tmp_path / "bag"))
    assert code == 0, output
    square = "--polygon=-0.6,-0.6,0.6,-0.6,0.6,0.6,-0.6,0.6"          # negative coordinates: one argument
    code, output = harness.run_agg("volume", str(tmp_path / "bag"), "--cell-height", "surface", square)
    assert code == 0 and "7 scanner clouds merged (frame map)" in output, output
    assert float(output.split("bulk volume ")[1].split(" m^3")[0]) == pytest.approx(true_m3, rel=0.02)
    code, output = harness.run_agg("volume", str(tmp_path / "bag"), "--frame", "odom", "--cell-height", "surface")
    assert code == ExitCode.USAGE and "'odom' is unknown" in output, output
    code, output = harness.run_agg("volume", str(folder / "scanner_0.ply"), "--cell-height", "surface")
    assert code == ExitCode.USAGE and "needs each point's scanner origin" in output, output
    code, output = harness.run_agg("volume", str(folder / "scanner_0.ply"), "--polygon=0,0,1,0")
    assert code == ExitCode.USAGE and "three or more" in output, output


def _write_ascii_pcd(path: Path, xyz: np.ndarray, viewpoint: str) -> None:
    """A PCD as PCL writes one, with its VIEWPOINT line (Open3D's writer puts the default)."""
    header = (f"# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
              f"COUNT 1 1 1\nWIDTH {len(xyz)}\nHEIGHT 1\nVIEWPOINT {viewpoint}\nPOINTS {len(xyz)}\nDATA ascii\n")
    path.write_text(header + "\n".join(f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in xyz) + "\n")


def test_agg_volume_of_a_surveys_station_files_reads_where_each_scanner_stood(harness, tmp_path):
    """A survey's stations as cloud files in one frame: a PCD's VIEWPOINT or a PLY's vp_x, vp_y,
    vp_z say where each scanner stood, or --scanner-origin does, once per file; the surface cell
    height of all of them together within 2%; a file without an origin, a miscount and a bad
    VIEWPOINT are named."""
    import open3d as o3d
    from agg_core.errors import UsageError
    from agg_tools.cli.volume import read_cloud_files

    xyz, viewpoints, true_m3 = _scanned_ball_and_block(np.random.default_rng(3))
    origins = np.unique(viewpoints, axis=0)
    files = []
    for index, origin in enumerate(origins):
        own = xyz[(viewpoints == origin).all(axis=1)]
        if index % 2:
            files.append(tmp_path / f"station_{index}.pcd")
            _write_ascii_pcd(files[-1], own, " ".join(f"{v:.6f}" for v in origin) + " 1 0 0 0")
        else:
            files.append(tmp_path / f"station_{index}.ply")
            cloud = o3d.t.geometry.PointCloud(o3d.core.Tensor(own.astype(np.float32)))
            for axis, name in enumerate(("vp_x", "vp_y", "vp_z")):
                cloud.point[name] = o3d.core.Tensor(np.full((len(own), 1), origin[axis], np.float32))
            o3d.t.io.write_point_cloud(str(files[-1]), cloud)
    points, read_origins, named = read_cloud_files(files)
    assert len(points) == len(xyz) and "station_1.pcd: its VIEWPOINT" in named and "vp_x, vp_y, vp_z" in named
    np.testing.assert_allclose(np.unique(read_origins, axis=0), origins, atol=1e-5)
    square = "--polygon=-0.6,-0.6,0.6,-0.6,0.6,0.6,-0.6,0.6"
    code, output = harness.run_agg("volume", *map(str, files), "--cell-height", "surface", square)
    assert code == 0 and f"{len(files)} cloud files" in output, output
    assert float(output.split("bulk volume ")[1].split(" m^3")[0]) == pytest.approx(true_m3, rel=0.02)

    bare = tmp_path / "bare.pcd"                                 # PCL's default VIEWPOINT: not stated
    _write_ascii_pcd(bare, xyz[: len(xyz) // 2], "0 0 0 1 0 0 0")
    assert read_cloud_files([bare, files[1]])[1] is None
    assert "no scanner origin in bare.pcd" in read_cloud_files([bare, files[1]])[2]
    stated = read_cloud_files([bare, files[1]], [np.zeros(3), origins[1]])[1]
    assert (stated[: len(xyz) // 2] == 0).all() and np.allclose(stated[len(xyz) // 2:], origins[1], atol=1e-5)
    with pytest.raises(UsageError, match="given 1 times for 2 cloud files"):
        read_cloud_files([bare, files[1]], [np.zeros(3)])
    broken = tmp_path / "broken.pcd"
    _write_ascii_pcd(broken, xyz[:200], "0 0 1")
    with pytest.raises(UsageError, match="broken.pcd: VIEWPOINT '0 0 1': not 7 numbers"):
        read_cloud_files([broken])
    code, output = harness.run_agg("volume", str(bare), "--scanner-origin=-1,0", "--cell-height", "surface")
    assert code == ExitCode.USAGE and "--scanner-origin -1,0: write X,Y,Z" in output, output
    code, output = harness.run_agg("volume", str(bare), "--surface-max-edge", "0")
    assert code == ExitCode.USAGE and "surface max_edge_m 0.0: a length in m above 0" in output, output


def _write_e57_scans(path: Path, xyz: np.ndarray, viewpoints: np.ndarray) -> np.ndarray:
    """The scans of each scanner as one E57 file, each scan in its scanner's own frame with its
    pose (yawed, as a TLS levels itself but faces anywhere; pye57 writes cartesian scans only).
    The scanner origins, in order."""
    import pye57
    from scipy.spatial.transform import Rotation

    origins = np.unique(viewpoints, axis=0)
    e57 = pye57.E57(str(path), mode="w")
    for index, origin in enumerate(origins):
        yaw = Rotation.from_euler("z", 40.0 * index, degrees=True)
        local = yaw.inv().apply(xyz[(viewpoints == origin).all(axis=1)] - origin)
        data = {"cartesianX": local[:, 0], "cartesianY": local[:, 1], "cartesianZ": local[:, 2]}
        data["intensity"] = np.full(len(local), 0.5, np.float32)
        qx, qy, qz, qw = yaw.as_quat()
        e57.write_scan_raw(data, name=f"station {index}", translation=origin, rotation=np.array([qw, qx, qy, qz]))
    e57.close()
    return origins


def _write_spherical_e57_scans(path: Path, scans: list[tuple[np.ndarray, np.ndarray | None]]) -> None:
    """An E57 file of scans in spherical coordinates (range, azimuth, elevation), as a TLS
    stores a station's native scan: each (points in its scanner's frame, the scanner's
    position in the file's frame, or None for no pose). pye57 writes cartesian scans only,
    so the scan nodes are built here with libE57Format's own node API, as pye57 builds its."""
    import uuid

    import pye57
    from pye57 import libe57

    e57 = pye57.E57(str(path), mode="w")
    image = e57.image_file
    for index, (local, position) in enumerate(scans):
        rae = {"sphericalRange": np.linalg.norm(local, axis=1),
               "sphericalAzimuth": np.arctan2(local[:, 1], local[:, 0]),
               "sphericalElevation": np.arcsin(local[:, 2] / np.linalg.norm(local, axis=1))}
        scan = libe57.StructureNode(image)
        scan.set("guid", libe57.StringNode(image, f"{{{uuid.uuid4()}}}"))
        scan.set("name", libe57.StringNode(image, f"station {index}"))
        if position is not None:
            pose = libe57.StructureNode(image)
            rotation = libe57.StructureNode(image)
            for axis, value in zip("wxyz", (1.0, 0.0, 0.0, 0.0)):
                rotation.set(axis, libe57.FloatNode(image, value))
            translation = libe57.StructureNode(image)
            for axis, value in zip("xyz", position):
                translation.set(axis, libe57.FloatNode(image, float(value)))
            pose.set("rotation", rotation)
            pose.set("translation", translation)
            scan.set("pose", pose)
        prototype = libe57.StructureNode(image)
        for name, values in rae.items():
            prototype.set(name, libe57.FloatNode(image, float(values.min()), libe57.E57_DOUBLE, float(values.min()),
                                                 float(values.max())))
        points = libe57.CompressedVectorNode(image, prototype, libe57.VectorNode(image, True))
        scan.set("points", points)
        e57.data3d.append(scan)
        arrays, buffers = e57.make_buffers(list(rae), len(local))
        for name, values in rae.items():
            arrays[name][:] = values
        writer = points.writer(buffers)
        writer.write(len(local))
        writer.close()
    e57.close()


def test_a_spherical_e57_scan_is_read_with_its_scanner_at_its_centre(harness, tmp_path):
    """A TLS station's native E57 scan, in spherical coordinates: read back in cartesian
    coordinates; without a pose its scanner stands at the file's origin (the centre of a
    spherical scan), with one at the pose; and the seven stations of the ball-and-block scene
    stored so measure its volume within 2% by the surface cell height, as the cartesian export."""
    from agg_core.cloudio import read_cloud_file

    xyz, viewpoints, true_m3 = _scanned_ball_and_block(np.random.default_rng(3))
    origins = np.unique(viewpoints, axis=0)
    overhead = origins[np.argmax(origins[:, 2])]
    local = xyz[(viewpoints == overhead).all(axis=1)] - overhead
    _write_spherical_e57_scans(tmp_path / "station.e57", [(local, None)])
    cloud = read_cloud_file(tmp_path / "station.e57")
    np.testing.assert_allclose(np.sort(cloud.xyz, axis=0), np.sort(local, axis=0), atol=1e-9)
    assert np.all(cloud.viewpoints == 0) and cloud.viewpoint_source == "its 1 spherical scan's centre", \
        cloud.viewpoint_source

    _write_spherical_e57_scans(tmp_path / "survey.e57", [(xyz[(viewpoints == origin).all(axis=1)] - origin, origin)
                                                         for origin in origins])
    cloud = read_cloud_file(tmp_path / "survey.e57")
    assert cloud.viewpoint_source == f"its {len(origins)} scan poses", cloud.viewpoint_source
    np.testing.assert_allclose(np.unique(cloud.viewpoints, axis=0), origins, atol=1e-9)
    np.testing.assert_allclose(np.sort(cloud.xyz, axis=0), np.sort(xyz, axis=0), atol=1e-9)
    code, output = harness.run_agg("volume", str(tmp_path / "survey.e57"), "--cell-height", "surface",
                                   "--polygon=-0.6,-0.6,0.6,-0.6,0.6,0.6,-0.6,0.6")
    assert code == 0, output
    assert float(output.split("bulk volume ")[1].split(" m^3")[0]) == pytest.approx(true_m3, rel=0.02)


def test_agg_volume_of_a_tls_e57_export_reads_every_scan_and_its_pose(harness, tmp_path):
    """An E57 file (ASTM E2807, what TLS software exports) with a scan per station, each in its
    scanner's frame with its pose: the points land in the file's frame, each scan's pose says
    where its scanner stood, and the surface cell height of the scans together is within 2%,
    read directly or through `agg bag from-clouds`; a damaged E57 is named."""
    from agg_core.cloudio import read_cloud_file

    xyz, viewpoints, true_m3 = _scanned_ball_and_block(np.random.default_rng(3))
    export = tmp_path / "survey.e57"
    origins = _write_e57_scans(export, xyz, viewpoints)
    cloud = read_cloud_file(export)
    assert len(cloud.xyz) == len(xyz) and cloud.viewpoint_source == f"its {len(origins)} scan poses"
    np.testing.assert_allclose(np.unique(cloud.viewpoints, axis=0), origins, atol=1e-9)
    last = (cloud.viewpoints == origins[-1]).all(axis=1)           # a yawed scan, back in the file's frame
    np.testing.assert_allclose(np.sort(cloud.xyz[last], axis=0),
                               np.sort(xyz[(viewpoints == origins[-1]).all(axis=1)], axis=0), atol=1e-6)
    assert cloud.fields["intensity"].shape == (len(xyz),)
    square = "--polygon=-0.6,-0.6,0.6,-0.6,0.6,0.6,-0.6,0.6"
    code, output = harness.run_agg("volume", str(export), "--cell-height", "surface", square)
    assert code == 0 and "survey.e57 (scanner origins: survey.e57: its 7 scan poses)" in output, output
    assert float(output.split("bulk volume ")[1].split(" m^3")[0]) == pytest.approx(true_m3, rel=0.02)
    code, output = harness.run_agg("bag", "from-clouds", str(export), "--out", str(tmp_path / "bag"))
    assert code == 0, output
    code, output = harness.run_agg("volume", str(tmp_path / "bag"), "--topic", "/lidar/points",
                                   "--cell-height", "surface", square)
    assert code == 0, output
    assert float(output.split("bulk volume ")[1].split(" m^3")[0]) == pytest.approx(true_m3, rel=0.02)

    # in survey coordinates (UTM): the bag's points are shifted near zero, their scanner origins with them
    far = np.array([512_000.0, 4_421_000.0, 210.0])
    _write_e57_scans(tmp_path / "utm.e57", xyz + far, viewpoints + far)
    code, output = harness.run_agg("bag", "from-clouds", str(tmp_path / "utm.e57"), "--out", str(tmp_path / "utm"))
    assert code == 0 and "coordinates shifted by -(511900, 4420900, 200) m" in output, output
    centre = far[:2] - (511900, 4420900)
    code, output = harness.run_agg("volume", str(tmp_path / "utm"), "--topic", "/lidar/points",
                                   "--cell-height", "surface", "--polygon=" + ",".join(
                                       f"{centre[0] + x:.3f},{centre[1] + y:.3f}"
                                       for x, y in ((-0.6, -0.6), (0.6, -0.6), (0.6, 0.6), (-0.6, 0.6))))
    assert code == 0, output
    assert float(output.split("bulk volume ")[1].split(" m^3")[0]) == pytest.approx(true_m3, rel=0.02)

    damaged = tmp_path / "damaged.e57"
    damaged.write_bytes(export.read_bytes()[:4096])
    code, output = harness.run_agg("volume", str(damaged))
    assert code == ExitCode.USAGE and "damaged.e57: not an E57 file libE57Format can read" in output, output
    assert "Debug info" not in output


def test_a_scanner_that_sees_all_around_is_triangulated_by_azimuth_and_elevation():
    from agg_core.volume import _view_triangles

    rng = np.random.default_rng(4)
    directions = rng.normal(size=(4000, 3))
    directions = directions[directions[:, 2] < 0.5]             # all around, below the horizon and above it
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    points = 2.0 * directions
    triangles = _view_triangles(points, np.zeros(3), max_edge_m=0.3)
    assert len(triangles) > len(points)                         # a surface, not a few slivers
    corners = points[triangles]
    assert np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max() <= 0.3
    assert len(_view_triangles(points[:2], np.zeros(3), max_edge_m=0.3)) == 0


@pytest.mark.parametrize("kwargs, reason", [
    ({"xyz": np.zeros((10, 3))}, "at least 100"),
    ({"base": "polygon", "polygon_xy": [(0, 0), (1, 0)]}, "three or more"),
    ({"base": "hull"}, "base 'hull'"),
    ({"cell_m": 0.0}, "must be positive"),
])
def test_bad_volume_input(kwargs, reason):
    arguments = {"xyz": _cone(np.random.default_rng(2), points=5000), **kwargs}
    with pytest.raises(ValueError, match=reason):
        pile_volume(**arguments)


def test_agg_volume_of_a_cloud_file_with_tonnage_in_us_units(harness, tmp_path):
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(_cone(np.random.default_rng(3))))
    o3d.io.write_point_cloud(str(tmp_path / "cone.ply"), cloud)
    code, output = harness.run_agg("volume", str(tmp_path / "cone.ply"), "--cell", "0.02", "--gs", "2.65",
                                   "--porosity", "0.4", "--units", "us", "--png", str(tmp_path / "height.png"))
    assert code == 0, output
    yards = float(output.split("bulk volume ")[1].split(" yd^3")[0])
    assert yards * 0.764554857984 == pytest.approx(CONE_M3, rel=0.02)
    tons = float(output.split("tonnage ")[1].split(" US tons")[0])
    assert tons == pytest.approx(CONE_M3 * 1590 / 907.18474, rel=0.03)
    assert (tmp_path / "height.png").stat().st_size > 1000
    code, output = harness.run_agg("volume", str(REPO / "bags" / "sensor_smoke"), "--topic", "/nope")
    assert code == ExitCode.USAGE and "/rig/lidar/points" in output
    code, output = harness.run_agg("volume", str(tmp_path / "cone.ply"), "--gs", "2.65")
    assert code == ExitCode.USAGE and "a specific gravity and a porosity" in output


def _sampled_true_surface(bag: Path) -> np.ndarray:
    """400,000 points of a simulated bag's stored true surface, seen straight from above."""
    import json

    import open3d as o3d
    from agg_core.truth import read_stored_surfaces

    vertices, faces = read_stored_surfaces(bag, json.loads((bag / "ground_truth.json").read_text())).surface()
    grid = np.random.default_rng(4).uniform(-1.3, 1.3, (400_000, 2))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(vertices.astype(np.float32), faces.astype(np.uint32))
    rays = np.column_stack([grid, np.full(len(grid), 5.0), np.zeros((len(grid), 2)), -np.ones(len(grid))])
    hit = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    return np.column_stack([grid, 5.0 - hit])[np.isfinite(hit)]


def test_the_reconstruction_evaluation_scores_the_bulk_volume_against_the_truth():
    """`agg eval recon` scores every cloud's bulk volume too: the stored true surface itself,
    sampled from above, comes out within a percent of it, by every base and cell height the
    command offers."""
    import json

    from agg_core.truth import read_stored_surfaces
    from agg_eval.recon import evaluate_metric_cloud

    bag = REPO / "bags" / "sim_uav_orbit"
    truth = json.loads((bag / "ground_truth.json").read_text())
    sampled, surface = _sampled_true_surface(bag), read_stored_surfaces(bag, truth).surface()
    for base in ("polygon", "plane"):                     # through the square's edge, or the ground plane
        for cell_height in ("mean", "median"):
            result = evaluate_metric_cloud(sampled, {}, truth, surface, in_world=True, cell_height=cell_height, base=base)
            assert abs(result["volume_error_pct"]) < 1.0, (base, cell_height, result)
            assert result["volume_m3"] > 0 and result["true_volume_m3"] > 0


def test_eval_volume_reads_the_stored_truth(harness, tmp_path):
    """A cloud sampled from the bundled orbit's stored true surface is measured against that
    surface within a percent: the evaluation and its truth agree (the reconstruction's own
    figure is the results page's)."""

    from agg_ros.convert import make_header, xyz_to_pointcloud2
    from agg_tools.bag import BagWriter, message_definition
    from agg_tools.bag.qos import RELIABLE_VOLATILE
    from rclpy.serialization import serialize_message

    bag = REPO / "bags" / "sim_uav_orbit"
    xyz = _sampled_true_surface(bag)
    with BagWriter(tmp_path / "results") as writer:
        writer.add_topic("/recon/cloud", "sensor_msgs/msg/PointCloud2", message_definition("sensor_msgs/msg/PointCloud2"),
                         [RELIABLE_VOLATILE])
        writer.write("/recon/cloud", 1, serialize_message(xyz_to_pointcloud2(xyz.astype(np.float32), make_header("map", 1))))
    code, output = harness.run_agg("eval", "volume", "--results", str(tmp_path / "results"), "--truth", str(bag))
    assert code == 0, output
    error = float(output.split("error ")[1].split("%")[0])
    assert abs(error) < 1.0, output
    for wrong, reason in ((["--base", "lowest"], "--base lowest is for --dataset"),
                          (["--ideal", "--cell-height", "surface"], "perfect depth maps carry no scanner origins")):
        code, output = harness.run_agg("eval", "volume", "--results", str(tmp_path / "results"), "--truth", str(bag),
                                       *wrong)
        assert code == 2 and reason in output, output


def test_eval_recon_scores_a_recorded_run_against_the_bags_truth(harness, tmp_path):
    """`agg eval recon --results` reads a multiview run's report, cloud and camera poses and
    scores them against the replayed bag's stored truth: a cloud sampled from the true
    surface with the true camera centres gives no scale error and the volume within a
    percent, with the ideal column beside it; a report saying the run failed is exit 9."""
    import json

    from agg_ros.convert import make_header, xyz_to_pointcloud2
    from agg_tools.bag import BagWriter, message_definition
    from agg_tools.bag.qos import RELIABLE_VOLATILE
    from geometry_msgs.msg import Pose, PoseArray
    from rclpy.serialization import serialize_message

    from agg_msgs.msg import ReconstructionReport

    bag = REPO / "bags" / "sim_uav_orbit"
    truth = json.loads((bag / "ground_truth.json").read_text())
    cameras = {camera["name"]: np.asarray(camera["world_to_camera"], float) for camera in truth["cameras"]}
    stamps = [image["stamp_ns"] for image in truth["images"]]
    poses = PoseArray(header=make_header("map", stamps[-1]))
    for image in truth["images"]:
        world_to_camera = cameras[image["camera"]]
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in
                                                             -world_to_camera[:3, :3].T @ world_to_camera[:3, 3])
        poses.poses.append(pose)

    sampled = _sampled_true_surface(bag).astype(np.float32)

    def record(folder: Path, ok: bool) -> None:
        report = ReconstructionReport(header=make_header("map", stamps[-1]), ok=ok, message="test" if ok else "no scale",
                                      images=len(stamps), registered=len(stamps) if ok else 0,
                                      registered_stamps_ns=stamps if ok else [], frame="poses",
                                      scale_m_per_unit=1.0, scale_residual=0.0, images_received=len(stamps))
        with BagWriter(folder) as writer:
            for topic, kind, message in (("/recon/report", "agg_msgs/msg/ReconstructionReport", report),
                                         ("/recon/cloud", "sensor_msgs/msg/PointCloud2",
                                          xyz_to_pointcloud2(sampled, make_header("map", stamps[-1]))),
                                         ("/recon/camera_poses", "geometry_msgs/msg/PoseArray", poses)):
                writer.add_topic(topic, kind, message_definition(kind), [RELIABLE_VOLATILE])
                writer.write(topic, stamps[-1], serialize_message(message))

    record(tmp_path / "results", ok=True)
    code, output = harness.run_agg("eval", "recon", "--results", str(tmp_path / "results"), "--truth", str(bag),
                                   "--cell-height", "median", "--base", "plane", "--json", str(tmp_path / "row.json"),
                                   timeout_s=300)
    assert code == 0, output
    row = json.loads((tmp_path / "row.json").read_text())
    assert row["registered_pct"] == 100 and abs(row["scale_error_pct"]) < 0.01, row
    assert abs(row["volume_error_pct"]) < 1.0 and row["surface_error_median_mm"] < 1.0, row
    # the ideal column: perfect depth maps from the bag's cameras, the measure's own bias there
    assert abs(row["ideal_volume_error_pct"]) < 3.0 and "ideal = the same measure" in output, row
    assert f"{row['ideal_volume_error_pct']:.2f}" in output.splitlines()[2], output
    record(tmp_path / "failed", ok=False)
    code, output = harness.run_agg("eval", "recon", "--results", str(tmp_path / "failed"), "--truth", str(bag))
    assert code == ExitCode.NO_RESULT and "no scale" in output, output


def test_a_piles_dataset_stores_each_scenes_surface_and_eval_volume_reads_it(harness, tmp_path):
    """`agg sim piles` stores every scene's true surface with it; `agg eval volume --dataset`
    measures each scan against it (a working chain on a small RR3 pile, not the results
    page's figure), and a scene whose truth stores no surface is named."""
    import json

    from agg_capture.core.datasets import write_piles
    from agg_core.truth import read_stored_surfaces

    piles = tmp_path / "piles"
    write_piles(piles, 1, 11, mix="RR3", rocks=27)
    document = json.loads((piles / "scene_0000.json").read_text())
    surfaces = read_stored_surfaces(piles, document)
    assert len(surfaces.rock_faces) == len(document["instances"]) == 27
    code, output = harness.run_agg("eval", "volume", "--dataset", str(piles), "--base", "plane",
                                   "--cell-height", "median")
    assert code == 0, output
    assert "inside the scanned square" in output, output
    error = float(output.split("error ")[1].split("%")[0])
    assert abs(error) < 10, output
    assert "not at rest" not in output, output
    code, output = harness.run_agg("eval", "volume", "--dataset", str(piles), "--base", "plane",
                                   "--cell-height", "surface")
    assert code == 0 and "surface height per cell" in output, output
    assert abs(float(output.split("error ")[1].split("%")[0])) < 5, output
    # a pile the simulator stopped while rocks still moved is named, and left out of the mean
    # of the piles at rest
    moving = {**document, "stats": {**document["stats"], "at_rest": False, "max_speed_m_s": 3.2}}
    (piles / "scene_0000.json").write_text(json.dumps(moving))
    code, output = harness.run_agg("eval", "volume", "--dataset", str(piles), "--base", "plane",
                                   "--cell-height", "median")
    assert code == 0 and "not at rest when the simulator stopped, fastest rock 3.20 m/s" in output, output
    assert "1 of them not at rest when the simulator stopped; none at rest" in output, output
    del document["stored_truth"]
    (piles / "scene_0000.json").write_text(json.dumps(document))
    code, output = harness.run_agg("eval", "volume", "--dataset", str(piles))
    assert code == ExitCode.USAGE and "scene_0000.json" in output and "stores no surfaces" in output, output


def test_perfect_depth_maps_from_the_orbit_cameras_show_the_volume_measures_own_bias():
    """A flawless multi-view stereo from the bundled orbit's 24 cameras (its stored true
    surface and ground cast from every camera: agg_eval.recon.ideal_depth_cloud) samples each
    rock's steep flanks as densely as the oblique cameras see them. A cell's mean height then
    falls well short of the cell's top (about -10% of this low pile's volume, written), while
    its median stays within a few percent: what `agg eval recon` and `agg eval volume` print as
    'ideal', the bias no reconstruction is to be credited with beating."""
    import json

    import open3d as o3d
    from agg_core.truth import read_stored_surfaces
    from agg_eval.recon import ideal_depth_cloud
    from agg_eval.volume import volume_against_truth

    bag = REPO / "bags" / "sim_uav_orbit"
    truth = json.loads((bag / "ground_truth.json").read_text())
    vertices, faces = read_stored_surfaces(bag, truth).surface()
    xyz = ideal_depth_cloud(truth, (vertices, faces))
    assert len(xyz) > 24 * 256 * 192 * 0.5                       # every camera sees the square
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(np.asarray(vertices, np.float32), np.asarray(faces, np.uint32))
    to_rocks = scene.compute_distance(o3d.core.Tensor(xyz[::50].astype(np.float32))).numpy()
    assert np.all(np.minimum(to_rocks, np.abs(xyz[::50, 2])) < 1e-4)      # on a rock or on the ground
    errors = {how: volume_against_truth(xyz, vertices, faces, truth["roi_m"], cell_height=how)[2]
              for how in ("mean", "median")}
    assert errors["mean"] < -5, errors                           # -10.2% when written
    assert abs(errors["median"]) < 2.5, errors                   # +0.6% when written


def test_the_ground_plane_refit_ends_on_one_plane_from_any_nearby_ransac_sample():
    """RANSAC's three points can change with the timing of Open3D's threads; the least-squares
    refit to the inliers, repeated until they stop changing, ends on the same plane from
    starting planes 1 mm and 0.2 degrees apart (one refit alone did not: the volume moved)."""
    from agg_core.volume import _refit_to_inliers

    rng = np.random.default_rng(4)
    ground = np.column_stack([rng.uniform(-1, 1, (20000, 2)), rng.normal(0, 0.002, 20000)])
    rocks = np.column_stack([rng.uniform(-0.3, 0.3, (5000, 2)), rng.uniform(0.004, 0.05, 5000)])
    xyz = np.vstack([ground, rocks])
    tilt = np.radians(0.2)
    starts = [np.array([0.0, 0.0, 1.0, 0.0]), np.array([np.sin(tilt), 0.0, np.cos(tilt), -0.001])]
    planes = [_refit_to_inliers(xyz, start, 0.005) for start in starts]
    np.testing.assert_allclose(planes[0], planes[1], atol=1e-12)
    assert abs(planes[0][3]) < 5e-4 and planes[0][2] > 0.9999
