"""Point cloud files of the field: PLY and PCD (Open3D's tensor I/O, which keeps intensity and
other per-point attributes), LAS / LAZ (laspy, LAZ through its lazrs backend) and E57 (ASTM
E2807, the exchange format of terrestrial laser scanners; pye57, the bindings of libE57Format),
read into numpy arrays with their per-point fields.

Survey clouds (LAS from a TLS or a UAV photogrammetry export) are often in projected
coordinates of hundreds of kilometres, where float32, the type of PointCloud2's x, y, z,
keeps only decimetres: `local_origin` gives the shift that brings them near zero (the
caller publishes it as a transform, so nothing is lost).

Where the file says where its scanner stood, `CloudFile.viewpoints` gives it per point: PCL's
viewpoint fields (vp_x, vp_y, vp_z, as cloud_merge publishes them), a PCD header's VIEWPOINT
(PCL's sensor origin, in the points' frame) or an E57 scan's pose (the scanner's origin in the
file's frame), which the surface cell height of agg_core.volume needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agg_core.errors import UsageError

__all__ = ["CLOUD_SUFFIXES", "CloudFile", "local_origin", "read_cloud_file"]

CLOUD_SUFFIXES = (".ply", ".pcd", ".las", ".laz", ".e57")
#: beyond this many metres from 0, float32 x, y, z lose centimetres: shift the cloud
LARGE_COORDINATE_M = 10_000.0


@dataclass
class CloudFile:
    path: Path
    xyz: np.ndarray                                   # (N, 3) float64, m, finite points only
    fields: dict[str, np.ndarray] = field(default_factory=dict)   # per point: rgb (N, 3) uint8, intensity, ...
    dropped_non_finite: int = 0
    viewpoints: np.ndarray | None = None              # (N, 3) float64, m: each point's scanner origin, if stated
    viewpoint_source: str = ""                        # where the file states them


def _read_open3d(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    import open3d as o3d

    cloud = o3d.t.io.read_point_cloud(str(path))
    if "positions" not in cloud.point or len(cloud.point.positions) == 0:
        raise UsageError(f"{path}: no points read (not a {path.suffix[1:].upper()} file Open3D can read, or empty)")
    xyz = cloud.point.positions.numpy().astype(np.float64)
    fields = {}
    for name in cloud.point:
        if name == "positions":
            continue
        values = cloud.point[name].numpy()
        if name == "colors":
            # Open3D gives colours as floats in [0, 1] or as the file's integers
            rgb = values * 255.0 if values.dtype.kind == "f" and values.max(initial=0) <= 1.0 else values
            fields["rgb"] = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
        elif values.ndim == 2 and values.shape[1] == 1:
            fields[name] = values[:, 0]
        elif name == "normals":
            fields.update({"normal_x": values[:, 0], "normal_y": values[:, 1], "normal_z": values[:, 2]})
    return xyz, fields


def _read_las(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    import laspy

    try:
        las = laspy.read(str(path))
    except (laspy.errors.LaspyException, OSError, ValueError) as error:
        raise UsageError(f"{path}: not a LAS/LAZ file laspy can read ({error})") from None
    if len(las.points) == 0:
        raise UsageError(f"{path}: no points")
    xyz = np.stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)], axis=1).astype(np.float64)
    names = set(las.point_format.dimension_names)
    fields = {"intensity": np.asarray(las.intensity, np.float32)}
    if "classification" in names:
        fields["classification"] = np.asarray(las.classification, np.uint8)
    if {"red", "green", "blue"} <= names:
        rgb = np.stack([np.asarray(las.red), np.asarray(las.green), np.asarray(las.blue)], axis=1)
        # LAS colours are 16-bit; some writers store 8-bit values in them
        fields["rgb"] = (rgb >> 8 if rgb.max(initial=0) > 255 else rgb).astype(np.uint8)
    if "gps_time" in names:
        fields["gps_time"] = np.asarray(las.gps_time, np.float64)
    return xyz, fields


def _read_e57(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray], str]:
    """Every scan of an E57 file in the file's frame (each scan's pose applied), its colour and
    intensity where it has them, and the scan's scanner origin per point (vp_x, vp_y, vp_z)
    where the file states it: a scan's pose, or, for a scan in spherical coordinates without
    one, the file's origin (the centre of a spherical scan is its scanner). A scan in
    cartesian coordinates without a pose (a registered export) states no origin."""
    import pye57
    from pye57.libe57 import E57Exception

    try:
        e57 = pye57.E57(str(path))
    except (E57Exception, OSError, ValueError) as error:
        raise UsageError(f"{path}: not an E57 file libE57Format can read ({_first_line(error)})") from None
    clouds, from_pose, from_centre = [], 0, 0
    try:
        count = e57.scan_count
        if count == 0:
            raise UsageError(f"{path}: no scans")
        for index in range(count):
            header = None
            try:
                header = e57.get_header(index)
                point_fields = set(header.point_fields)
                scan = e57.read_scan(index, intensity="intensity" in point_fields,
                                     colors={"colorRed", "colorGreen", "colorBlue"} <= point_fields, transform=True,
                                     ignore_missing_fields=True)     # the invalid-state field is optional
            except Exception as error:                   # pye57 raises bare Exception, ValueError, KeyError, E57Exception
                raise UsageError(f"{path}: scan {index} ({_e57_scan_name(header)}) could not be read "
                                 f"({_first_line(error)})") from None
            xyz = np.stack([scan["cartesianX"], scan["cartesianY"], scan["cartesianZ"]], axis=1).astype(np.float64)
            cloud = {"xyz": xyz}
            if "intensity" in scan:
                cloud["intensity"] = np.asarray(scan["intensity"], np.float32)
            if "colorRed" in scan:
                rgb = np.stack([scan["colorRed"], scan["colorGreen"], scan["colorBlue"]], axis=1).astype(np.float64)
                top = _e57_colour_maximum(header, rgb)
                cloud["rgb"] = np.clip(np.rint(rgb * (255.0 / top)), 0, 255).astype(np.uint8)
            if header.has_pose():
                cloud["viewpoint"] = e57.scan_position(index)[0]
                from_pose += 1
            elif "sphericalRange" in point_fields:
                cloud["viewpoint"] = np.zeros(3)
                from_centre += 1
            clouds.append(cloud)
    finally:
        e57.close()
    xyz = np.concatenate([c["xyz"] for c in clouds])
    if len(xyz) == 0:
        raise UsageError(f"{path}: no points in its {count} scan(s)")
    fields: dict[str, np.ndarray] = {}
    for name in ("intensity", "rgb"):
        if all(name in c for c in clouds):          # a field only some scans have is left out
            fields[name] = np.concatenate([c[name] for c in clouds])
    source = ""
    if from_pose + from_centre == len(clouds):
        from agg_core.cloudprep import VIEWPOINT_FIELDS

        viewpoints = np.concatenate([np.broadcast_to(c["viewpoint"], c["xyz"].shape) for c in clouds])
        fields.update({name: viewpoints[:, axis] for axis, name in enumerate(VIEWPOINT_FIELDS)})
        stated = [f"{from_pose} scan pose{'s' if from_pose > 1 else ''}"] if from_pose else []
        if from_centre:
            stated.append(f"{from_centre} spherical scan{'s' if from_centre > 1 else ''}'s "
                          f"centre{'s' if from_centre > 1 else ''}")
        source = "its " + " and ".join(stated)
    return xyz, fields, source


def _first_line(error: BaseException) -> str:
    """libE57Format's messages carry a page of debug context after the reason."""
    lines = str(error).strip().splitlines()
    return lines[0] if lines else type(error).__name__


def _e57_scan_name(header) -> str:
    if header is None:
        return "no readable header"
    try:
        return str(header.node["name"].value())
    except Exception:                                # name is optional in E2807
        return "unnamed"


def _e57_colour_maximum(header, rgb: np.ndarray) -> float:
    """The top of the colour range the scan states (colorLimits), else 255 or 65535 by its
    values: E57 colours are integers of any range."""
    try:
        top = float(max(header.node["colorLimits"][f"color{c}Maximum"].value() for c in ("Red", "Green", "Blue")))
    except Exception:                                # colorLimits is optional in E2807
        top = 0.0
    if top > 0:
        return top
    return 255.0 if rgb.max(initial=0) <= 255 else 65535.0


def _pcd_viewpoint(path: Path) -> np.ndarray | None:
    """The translation of a PCD header's VIEWPOINT (tx ty tz qw qx qy qz): the sensor's origin in
    the points' frame (PCL's sensor_origin_). None where there is none or it is PCL's default,
    0 0 0 1 0 0 0, which writers put in every cloud without a sensor pose."""
    with open(path, "rb") as handle:
        for _ in range(32):                          # the header is a dozen lines before DATA
            words = handle.readline().split()
            if not words or words[0] == b"DATA":
                break
            if words[0] == b"VIEWPOINT":
                try:
                    values = [float(word) for word in words[1:]]
                except ValueError:
                    values = []
                if len(values) != 7:
                    raise UsageError(f"{path}: VIEWPOINT {b' '.join(words[1:]).decode(errors='replace')!r}: "
                                     "not 7 numbers (tx ty tz qw qx qy qz)")
                return None if values == [0, 0, 0, 1, 0, 0, 0] else np.array(values[:3])
    return None


def read_cloud_file(path: str | Path) -> CloudFile:
    """The finite points of a PLY, PCD, LAS, LAZ or E57 file with their fields; a file that is
    missing, of another kind, unreadable, empty or without a finite point is a UsageError
    naming it."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        raise UsageError(f"{path}: not a point cloud file ({', '.join(CLOUD_SUFFIXES)})")
    stated = ""
    if suffix in (".las", ".laz"):
        xyz, fields = _read_las(path)
    elif suffix == ".e57":
        xyz, fields, stated = _read_e57(path)
    else:
        xyz, fields = _read_open3d(path)
    finite = np.isfinite(xyz).all(axis=1)
    if not finite.any():
        raise UsageError(f"{path}: no finite point among {len(xyz)}")
    if not finite.all():
        xyz = xyz[finite]
        fields = {name: values[finite] for name, values in fields.items()}
    from agg_core.cloudprep import VIEWPOINT_FIELDS

    viewpoints, viewpoint_source = None, ""
    if all(name in fields for name in VIEWPOINT_FIELDS):
        viewpoints = np.stack([fields[name] for name in VIEWPOINT_FIELDS], axis=1).astype(np.float64)
        viewpoint_source = stated or "its points' vp_x, vp_y, vp_z"
    elif suffix == ".pcd" and (origin := _pcd_viewpoint(path)) is not None:
        viewpoints = np.broadcast_to(origin, xyz.shape).copy()
        viewpoint_source = f"its VIEWPOINT {origin[0]:g} {origin[1]:g} {origin[2]:g}"
    return CloudFile(path, xyz, fields, int((~finite).sum()), viewpoints, viewpoint_source)


def local_origin(clouds: list[np.ndarray]) -> np.ndarray:
    """A shift (3,) that brings far-off clouds near zero: the floor of their lowest corner to
    whole hundreds of metres where any coordinate is beyond LARGE_COORDINATE_M, else zeros."""
    lowest = np.min([c.min(axis=0) for c in clouds], axis=0)
    highest = np.max([c.max(axis=0) for c in clouds], axis=0)
    if max(np.abs(lowest).max(), np.abs(highest).max()) <= LARGE_COORDINATE_M:
        return np.zeros(3)
    return np.floor(lowest / 100.0) * 100.0
