"""`agg bag from-clouds`: point cloud files of the field (PLY, PCD, LAS, LAZ, E57) as a PointCloud2
bag that the LiDAR graphs answer.

Two layouts:
  sequence (default)   every file one cloud on one topic (`--topic`), in `--frame`, stamped
                       `--period` apart in name order: scans of one scanner over time, or
                       registered clouds of a survey
  per scanner          every file one scanner's cloud of one scan, on <prefix>/<name>/points
                       in frame <name>, all stamped alike; `--poses YAML` gives each scanner's
                       pose in `--frame`, written as /tf_static (what cloud_merge uses)

Far-off survey coordinates (UTM) are shifted near zero (agg_core.cloudio.local_origin) and the
shift is written as a static transform from `--georef-frame` to `--frame`, so the clouds stay
exact in float32 and the georeference is kept.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from agg_core.cloudio import CLOUD_SUFFIXES, CloudFile, local_origin, read_cloud_file
from agg_core.errors import UsageError
from agg_core.frames import matrix_from

from agg_tools.inputs import files_named, natural_key

__all__ = ["CloudPlan", "find_clouds", "frame_name", "plan_clouds", "read_poses_yaml"]


@dataclass
class CloudPlan:
    cloud: CloudFile
    topic: str
    frame: str
    stamp_ns: int


def find_clouds(sources: list[str]) -> list[Path]:
    """Cloud files from folders, files or globs, in natural name order; none is a UsageError."""
    found: list[Path] = []
    for source in sources:
        matched = files_named(source, CLOUD_SUFFIXES)
        if not matched and not Path(source).is_dir():
            raise UsageError(f"{source}: no such file, folder or match")
        found += matched
    clouds = sorted(dict.fromkeys(found), key=natural_key)
    if not clouds:
        raise UsageError(f"{' '.join(sources)}: no point cloud files ({', '.join(CLOUD_SUFFIXES)}) there")
    return clouds


def frame_name(path: Path) -> str:
    """A ROS frame and topic name from a file's name: letters, digits and underscores."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", path.stem)
    return name if name[:1].isalpha() else f"scanner_{name}"


def read_poses_yaml(path: Path) -> dict[str, np.ndarray]:
    """Scanner poses: {scanners: {NAME: {translation: [x, y, z], rotation: [qx, qy, qz, qw]} or
    {matrix: 4 x 4 rows}}}, NAME the file's name without suffix; 4 x 4 matrices out."""
    try:
        document = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise UsageError(f"{path}: not a readable YAML file ({error})") from None
    scanners = document.get("scanners") if isinstance(document, dict) else None
    if not isinstance(scanners, dict) or not scanners:
        raise UsageError(f"{path}: needs a mapping 'scanners: {{NAME: {{translation: [...], rotation: [...]}}}}'")
    poses = {}
    for name, entry in scanners.items():
        where = f"{path}: scanner {name!r}"
        try:
            if isinstance(entry, dict) and "matrix" in entry:
                matrix = np.asarray(entry["matrix"], dtype=np.float64)
                if matrix.shape != (4, 4) or not np.isfinite(matrix).all() or \
                        not np.allclose(matrix[:3, :3] @ matrix[:3, :3].T, np.eye(3), atol=1e-6):
                    raise ValueError("matrix must be a finite 4 x 4 rigid transform")
            elif isinstance(entry, dict) and "translation" in entry and "rotation" in entry:
                if len(entry["translation"]) != 3 or len(entry["rotation"]) != 4:
                    raise ValueError("translation has 3 numbers, rotation 4 (qx, qy, qz, qw)")
                matrix = matrix_from([float(v) for v in entry["translation"]], [float(v) for v in entry["rotation"]])
            else:
                raise ValueError("give translation and rotation, or matrix")
        except (TypeError, ValueError) as error:
            raise UsageError(f"{where}: {error}") from None
        poses[frame_name(Path(str(name)))] = matrix
    return poses


def plan_clouds(paths: list[Path], *, per_scanner: bool, topic: str, frame: str, start_ns: int,
                period_s: float, poses: dict[str, np.ndarray] | None) -> tuple[list[CloudPlan], np.ndarray]:
    """Every file read (a bad one is an error before anything is written); the plan and the
    origin shift (3,) applied to every cloud."""
    if period_s <= 0:
        raise UsageError(f"--period {period_s}: seconds between clouds, above 0")
    clouds = [read_cloud_file(path) for path in paths]
    plans = []
    if per_scanner:
        names = [frame_name(c.path) for c in clouds]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise UsageError(f"two files give the scanner name {', '.join(repeated)}: rename one")
        if poses is not None:
            missing = [n for n in names if n not in poses]
            if missing:
                raise UsageError(f"--poses has no pose for {', '.join(missing)} (it has {', '.join(poses)})")
        prefix = "/" + topic.strip("/")
        for cloud, name in zip(clouds, names):
            plans.append(CloudPlan(cloud, f"{prefix}/{name}/points", name if poses is not None else frame, start_ns))
        # scanner clouds are in their own frames: only clouds in the target frame are shifted
        origin = local_origin([c.xyz for c in clouds]) if poses is None else np.zeros(3)
    else:
        for index, cloud in enumerate(clouds):
            plans.append(CloudPlan(cloud, "/" + topic.strip("/"), frame, start_ns + round(index * period_s * 1e9)))
        origin = local_origin([c.xyz for c in clouds])
    return plans, origin
