"""Scale references placed in scenes, as in the seed's field procedures.

- stockpile photos: a blue calibration ball of 2.25 in. (5.7 cm) diameter (ch. 5);
- conveyor / single-rock images: a white calibration ball of 1.5 in. (38.1 mm) (ch. 4);
- 3D reconstruction: three coloured blocks (red, blue, yellow) with a black cross on top,
  at known distances from each other (ch. 10's marker system).
Labels: balls 1000, blocks 1001-1003 (rock instances are 1..999 in the masks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
from agg_core.rig import STOCKPILE_BALL_DIAMETER_M

__all__ = ["BALL_LABEL", "BLOCK_LABELS", "TURNTABLE_COLOURS", "TURNTABLE_LABELS", "ScaleReference", "calibration_ball",
           "marker_blocks", "turntable_labels"]

BALL_LABEL = 1000
BLOCK_LABELS = (1001, 1002, 1003)
BLUE = np.array([0.08, 0.22, 0.62])
WHITE = np.array([0.85, 0.85, 0.85])
_BLOCK_COLOURS = (np.array([0.65, 0.08, 0.06]), np.array([0.08, 0.20, 0.60]), np.array([0.80, 0.68, 0.08]))


@dataclass(frozen=True)
class ScaleReference:
    """A reference object: meshes (vertices, faces, label, albedo) and its true geometry."""

    kind: str
    meshes: tuple
    centre: np.ndarray              # (3,) m; for blocks, the first block's top centre
    size_m: float                   # ball diameter, or block edge
    marker_points: np.ndarray       # (K, 3) m: ball centre, or the blocks' top-cross centres


def calibration_ball(centre, *, diameter_m: float = STOCKPILE_BALL_DIAMETER_M, colour: str = "blue") -> ScaleReference:
    sphere = o3d.geometry.TriangleMesh.create_sphere(radius=diameter_m / 2, resolution=30)
    sphere.translate(np.asarray(centre, float))
    albedo = BLUE if colour == "blue" else WHITE
    mesh = (np.asarray(sphere.vertices), np.asarray(sphere.triangles), BALL_LABEL, albedo)
    return ScaleReference("ball", (mesh,), np.asarray(centre, float), diameter_m, np.asarray([centre], float))


def marker_blocks(origin, *, edge_m: float = 0.10, spacing_m: float = 0.8, yaw: float = 0.0) -> ScaleReference:
    """Red, blue, yellow cubes on the ground at the corners of a right angle (legs of
    spacing_m), each with a black cross (two thin bars) on its top face."""
    origin = np.asarray(origin, float)
    c, s = np.cos(yaw), np.sin(yaw)
    offsets = [np.zeros(3), np.array([spacing_m * c, spacing_m * s, 0]), np.array([-spacing_m * s, spacing_m * c, 0])]
    meshes, tops = [], []
    for label, colour, offset in zip(BLOCK_LABELS, _BLOCK_COLOURS, offsets):
        base = origin + offset
        cube = o3d.geometry.TriangleMesh.create_box(edge_m, edge_m, edge_m).translate(base - [edge_m / 2, edge_m / 2, 0])
        meshes.append((np.asarray(cube.vertices), np.asarray(cube.triangles), label, colour))
        for sx, sy in ((edge_m * 0.8, edge_m * 0.12), (edge_m * 0.12, edge_m * 0.8)):
            bar = o3d.geometry.TriangleMesh.create_box(sx, sy, 0.002).translate(base + [-sx / 2, -sy / 2, edge_m])
            meshes.append((np.asarray(bar.vertices), np.asarray(bar.triangles), label, np.array([0.03, 0.03, 0.03])))
        tops.append(base + [0, 0, edge_m])
    return ScaleReference("blocks", tuple(meshes), tops[0], edge_m, np.asarray(tops))


#: turntable corner labels in order around the square (agg_recon3d markers' TURNTABLE_ORDER)
TURNTABLE_COLOURS = {"red": _BLOCK_COLOURS[0], "green": np.array([0.08, 0.45, 0.12]), "blue": _BLOCK_COLOURS[1],
                     "yellow": _BLOCK_COLOURS[2]}
TURNTABLE_LABELS = (1011, 1012, 1013, 1014)


def turntable_labels(side_m: float = 0.30, *, size_m: float = 0.03) -> ScaleReference:
    """Red, green, blue and yellow square labels (1 mm thick) at the corners of a square of
    `side_m` centred on the origin, in that order around it (seed ch. 6's background
    markers for particle reconstruction)."""
    half = side_m / 2
    corners = ((-half, -half), (half, -half), (half, half), (-half, half))
    meshes, centres = [], []
    for label, colour, (x, y) in zip(TURNTABLE_LABELS, TURNTABLE_COLOURS.values(), corners):
        box = o3d.geometry.TriangleMesh.create_box(size_m, size_m, 0.001).translate((x - size_m / 2, y - size_m / 2, 0))
        meshes.append((np.asarray(box.vertices), np.asarray(box.triangles), label, colour))
        centres.append((x, y, 0.001))
    return ScaleReference("turntable", tuple(meshes), np.zeros(3), side_m, np.asarray(centres))
