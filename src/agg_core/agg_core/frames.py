"""Coordinate frames: a transform tree fed by /tf and /tf_static, as tf2 keeps one.

tf2_ros does not install here (no Jazzy wheel of tf2 or tf2_ros exists; a rig from apt has
them), and the nodes need only what tf2's buffer does for a consumer: static and timed
transforms between named frames, a chain through the tree, interpolation between two stamps
and clear errors when a frame is unknown or a stamp is outside what was received. This is
that, on numpy and scipy's rotations, fed by tf2_msgs/TFMessage in agg_ros.tf.

Conventions are tf2's: a transform (parent, child) maps points of the child frame into the
parent frame; lookup(target, source) maps points of `source` into `target`.
"""

from __future__ import annotations

import bisect
import threading
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

__all__ = ["TransformError", "TransformTree", "StampedTransform", "matrix_from", "transform_points"]


class TransformError(LookupError):
    """No transform between two frames at a stamp (unknown frame, no chain, stamp outside the data)."""


@dataclass(frozen=True)
class StampedTransform:
    parent: str
    child: str
    stamp_ns: int
    translation: tuple[float, float, float]
    rotation_xyzw: tuple[float, float, float, float]

    def matrix(self) -> np.ndarray:
        return matrix_from(self.translation, self.rotation_xyzw)


def matrix_from(translation, rotation_xyzw) -> np.ndarray:
    """4 x 4 homogeneous matrix of a translation (m) and a unit quaternion (x, y, z, w)."""
    quaternion = np.asarray(rotation_xyzw, dtype=np.float64)
    norm = np.linalg.norm(quaternion)
    if not np.isfinite(norm) or norm < 1e-9 or not np.all(np.isfinite(translation)):
        raise ValueError(f"not a transform: translation {tuple(translation)}, rotation {tuple(rotation_xyzw)}")
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_quat(quaternion / norm).as_matrix()
    matrix[:3, 3] = translation
    return matrix


def transform_points(matrix: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """(N, 3) points mapped by a 4 x 4 matrix, in float64 (non-finite points stay non-finite)."""
    xyz = np.asarray(xyz, dtype=np.float64)
    return xyz @ matrix[:3, :3].T + matrix[:3, 3]


class _Edge:
    """One child's transforms to its parent: static, or a time-ordered cache."""

    def __init__(self, parent: str, static: bool, cache_ns: int) -> None:
        self.parent = parent
        self.static = static
        self.cache_ns = cache_ns
        self.stamps: list[int] = []
        self.transforms: list[StampedTransform] = []

    def insert(self, transform: StampedTransform) -> None:
        if self.static:
            self.stamps, self.transforms = [transform.stamp_ns], [transform]
            return
        stamps = self.stamps
        if not stamps or transform.stamp_ns > stamps[-1]:          # the usual case: in time order
            stamps.append(transform.stamp_ns)
            self.transforms.append(transform)
        else:
            index = bisect.bisect_left(stamps, transform.stamp_ns)
            if stamps[index] == transform.stamp_ns:
                self.transforms[index] = transform
            else:
                stamps.insert(index, transform.stamp_ns)
                self.transforms.insert(index, transform)
        expired = bisect.bisect_left(stamps, stamps[-1] - self.cache_ns)
        if expired:
            del stamps[:expired], self.transforms[:expired]

    def matrix_at(self, stamp_ns: int, child: str) -> np.ndarray:
        if self.static or stamp_ns == 0:
            return self.transforms[-1].matrix()
        stamps = self.stamps
        if stamp_ns < stamps[0] or stamp_ns > stamps[-1]:
            if len(stamps) == 1:
                raise TransformError(f"{self.parent} -> {child}: one transform at {stamps[0]} ns, asked at {stamp_ns} ns "
                                     "(a moving frame is interpolated between two stamps)")
            raise TransformError(f"{self.parent} -> {child}: asked at {stamp_ns} ns, transforms from {stamps[0]} to "
                                 f"{stamps[-1]} ns (extrapolation)")
        index = bisect.bisect_left(stamps, stamp_ns)
        if stamps[index] == stamp_ns:
            return self.transforms[index].matrix()
        before, after = self.transforms[index - 1], self.transforms[index]
        fraction = (stamp_ns - before.stamp_ns) / (after.stamp_ns - before.stamp_ns)
        rotation = Slerp([0.0, 1.0], Rotation.from_quat([before.rotation_xyzw, after.rotation_xyzw]))(fraction)
        matrix = np.eye(4)
        matrix[:3, :3] = rotation.as_matrix()
        matrix[:3, 3] = (1 - fraction) * np.asarray(before.translation) + fraction * np.asarray(after.translation)
        return matrix


class TransformTree:
    """Thread-safe tree of frames. Static transforms never expire; timed ones are kept for
    `cache_s` (tf2's default: 10 s). A stamp of 0 asks for the latest transforms."""

    def __init__(self, cache_s: float = 10.0) -> None:
        self._cache_ns = int(cache_s * 1e9)
        self._edges: dict[str, _Edge] = {}          # child -> edge to its parent
        self._lock = threading.Lock()

    def set_transform(self, transform: StampedTransform, *, static: bool) -> None:
        parent, child = transform.parent.lstrip("/"), transform.child.lstrip("/")
        if not parent or not child or parent == child:
            raise ValueError(f"transform {transform.parent!r} -> {transform.child!r}: frames must be named and differ")
        transform.matrix()                          # refuse NaN or a zero quaternion here, not at lookup
        transform = StampedTransform(parent, child, transform.stamp_ns, tuple(transform.translation),
                                     tuple(transform.rotation_xyzw))
        with self._lock:
            edge = self._edges.get(child)
            if edge is None or edge.parent != parent or edge.static != static:
                # tf2 semantics: a child has one parent; a new parent or kind replaces the old
                edge = self._edges[child] = _Edge(parent, static, self._cache_ns)
            edge.insert(transform)

    def frames(self) -> list[str]:
        with self._lock:
            return sorted(set(self._edges) | {e.parent for e in self._edges.values()})

    def _chain_to_root(self, frame: str) -> list[str]:
        chain = [frame]
        while chain[-1] in self._edges:
            parent = self._edges[chain[-1]].parent
            if parent in chain:
                raise TransformError(f"the frames form a loop: {' -> '.join(chain + [parent])}")
            chain.append(parent)
        return chain

    def lookup(self, target: str, source: str, stamp_ns: int = 0) -> np.ndarray:
        """4 x 4 matrix mapping points of `source` into `target` at `stamp_ns` (0: latest)."""
        target, source = target.lstrip("/"), source.lstrip("/")
        if target == source:
            return np.eye(4)
        with self._lock:
            known = set(self._edges) | {e.parent for e in self._edges.values()}
            for frame in (target, source):
                if frame not in known:
                    listed = ", ".join(sorted(known)) or "none yet"
                    raise TransformError(f"frame {frame!r} is unknown (frames received on /tf and /tf_static: {listed})")
            up_source, up_target = self._chain_to_root(source), self._chain_to_root(target)
            common = next((f for f in up_source if f in up_target), None)
            if common is None:
                raise TransformError(f"frames {source!r} and {target!r} are in two unconnected trees "
                                     f"(roots {up_source[-1]!r} and {up_target[-1]!r})")
            source_to_common = np.eye(4)
            for child in up_source[:up_source.index(common)]:
                source_to_common = self._edges[child].matrix_at(stamp_ns, child) @ source_to_common
            target_to_common = np.eye(4)
            for child in up_target[:up_target.index(common)]:
                target_to_common = self._edges[child].matrix_at(stamp_ns, child) @ target_to_common
        return np.linalg.inv(target_to_common) @ source_to_common

    def can_transform(self, target: str, source: str, stamp_ns: int = 0) -> bool:
        try:
            self.lookup(target, source, stamp_ns)
            return True
        except TransformError:
            return False
