"""Ground truth stored with the data it belongs to, in open formats, read back by every
evaluation, demo report and test: nothing re-runs the simulator to rebuild a world (a
rebuilt world is the same world only where every library's floating-point path is).

A bag or dataset folder keeps its truth in `ground_truth.json` and, for geometry, gzipped
binary PLY meshes beside it. The JSON's "stored_truth" block names the files:

    "stored_truth": {
        "format_version": 1,
        "surface": "truth/surface.ply.gz",          # every true surface a sensor saw, one mesh
        "rocks": [{"instance_id": 7, "first_face": 0, "face_count": 1996}, ...]
    }

`rocks` gives each rock's faces within the surface mesh, in its final pose (world frame,
metres), so per-rock truth (which rock a reconstructed point lies on) needs no simulator.
"""

from __future__ import annotations

import gzip
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agg_core.errors import AggError

__all__ = ["TRUTH_FORMAT_VERSION", "StoredSurfaces", "TruthError", "read_mesh", "read_stored_surfaces",
           "write_mesh", "write_stored_surfaces"]

TRUTH_FORMAT_VERSION = 1
_SURFACE_FILE = "truth/surface.ply.gz"


class TruthError(AggError, ValueError):
    """Stored truth that is missing, of an unknown format version, or unreadable."""


def write_mesh(path: str | Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """A triangle mesh as binary little-endian PLY (Open3D's writer), gzipped when `path`
    ends in .gz. vertices: (N, 3) m, written as float32 (0.1 micrometre at 1 m: the
    precision every consumer, Open3D's raycaster included, works at); faces: (M, 3) int."""
    import open3d as o3d

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(vertices, np.float32).astype(np.float64)),
                                     o3d.utility.Vector3iVector(np.asarray(faces, np.int32)))
    with tempfile.TemporaryDirectory() as folder:
        plain = Path(folder) / "mesh.ply"
        if not o3d.io.write_triangle_mesh(str(plain), mesh, write_ascii=False, compressed=False,
                                          write_vertex_normals=False, write_vertex_colors=False,
                                          write_triangle_uvs=False):
            raise TruthError(f"{path}: Open3D could not write the mesh")
        data = plain.read_bytes()
    path.write_bytes(gzip.compress(data, compresslevel=9, mtime=0) if path.suffix == ".gz" else data)


def read_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (N, 3) float64 m, faces (M, 3) int64) of a PLY mesh, gzipped or not."""
    import open3d as o3d

    path = Path(path)
    if not path.is_file():
        raise TruthError(f"{path}: no such truth mesh")
    data = path.read_bytes()
    if path.suffix == ".gz":
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError) as error:
            raise TruthError(f"{path}: not a gzip file ({error})") from None
    handle, plain = tempfile.mkstemp(suffix=".ply")
    try:
        with os.fdopen(handle, "wb") as out:
            out.write(data)
        mesh = o3d.io.read_triangle_mesh(plain)
    finally:
        os.unlink(plain)
    vertices, faces = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.triangles, np.int64)
    if not len(vertices) or not len(faces):
        raise TruthError(f"{path}: not a triangle mesh Open3D can read")
    return vertices, faces


@dataclass(frozen=True)
class StoredSurfaces:
    """The true surfaces of a recording: `vertices` (N, 3) m and `faces` (M, 3) in the world
    frame, and each rock's faces within them."""

    vertices: np.ndarray
    faces: np.ndarray
    rock_faces: dict[int, tuple[int, int]]          # instance id -> (first face, face count)

    def surface(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices, self.faces

    def rock_meshes(self) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """(instance id, vertices, faces) per rock: the shared vertex array, its own faces."""
        return [(rock, self.vertices, self.faces[first:first + count])
                for rock, (first, count) in self.rock_faces.items()]


def write_stored_surfaces(folder: str | Path, truth: dict, vertices: np.ndarray, faces: np.ndarray,
                          rock_faces: list[tuple[int, int, int]], *, surface: str = _SURFACE_FILE) -> dict:
    """Write the surface mesh under `folder` (as `surface`, relative: a dataset of several
    scenes names one per scene) and add its "stored_truth" block to `truth` (the document
    written beside it). rock_faces: (instance id, first face, count)."""
    write_mesh(Path(folder) / surface, vertices, faces)
    truth["stored_truth"] = {"format_version": TRUTH_FORMAT_VERSION, "surface": surface,
                             "rocks": [{"instance_id": int(r), "first_face": int(f), "face_count": int(c)}
                                       for r, f, c in rock_faces]}
    return truth


def read_stored_surfaces(folder: str | Path, truth: dict | None = None) -> StoredSurfaces:
    """The stored surfaces of a bag or dataset folder (its ground_truth.json names them)."""
    folder = Path(folder)
    if truth is None:
        document = folder / "ground_truth.json"
        if not document.is_file():
            raise TruthError(f"{folder}: no ground_truth.json")
        truth = json.loads(document.read_text())
    stored = truth.get("stored_truth")
    if not stored:
        raise TruthError(f"{folder}: its ground truth stores no surfaces (made before stored truth: "
                         "regenerate it with `agg sim`)")
    if stored.get("format_version") != TRUTH_FORMAT_VERSION:
        raise TruthError(f"{folder}: stored truth format {stored.get('format_version')!r}, this version reads "
                         f"{TRUTH_FORMAT_VERSION}")
    vertices, faces = read_mesh(folder / stored["surface"])
    rocks = {int(r["instance_id"]): (int(r["first_face"]), int(r["face_count"])) for r in stored["rocks"]}
    if any(first < 0 or first + count > len(faces) for first, count in rocks.values()):
        raise TruthError(f"{folder}: a rock's faces lie outside {stored['surface']}")
    return StoredSurfaces(vertices, faces, rocks)
