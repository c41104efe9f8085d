"""Exact minimum-volume bounding box of a 3D point set: the box that gives a, b, c and 3D FER.

The box depends only on the convex hull. O'Rourke (1985) showed that a minimum box has two
adjacent faces flush with edges of the hull; Jylänki (2015, "An exact algorithm for
finding minimum oriented bounding boxes") refined this into three finite families of
orientations, one of which holds the optimum:

1. a box face flush with a hull face;
2. two opposite box faces flush with two hull edges (the face normal is the cross product of
   the edge directions);
3. three mutually adjacent box faces, each flush with a hull edge (at most two orientations
   per edge triple, from a quadratic).

For families 1 and 2 the face normal u is fixed and the rest is the minimum-area rectangle of
the hull's projection along u, whose side is flush with a projected silhouette edge (rotating
calipers), so every candidate is a concrete orientation measured against all hull vertices.
Only orientations where each named edge really supports its box face are kept (the edge's
arc on the Gauss sphere contains the face normal), which keeps the count near linear in the
hull size. Every candidate is a valid enclosing box, so the smallest is exact as soon as the
families contain the optimum.

Large hulls are solved on a growing subset of their vertices: the optimum for a subset is a
lower bound for the whole hull and the same orientation applied to all vertices an upper
bound; vertices outside the subset's box are added until the two meet, so the answer stays
exact (certified to `_CERTIFIED_REL`).

Cost: rock hulls (150-300 vertices) take tens of milliseconds in one to three rounds
(`tools/bench_box.py`); highly symmetric hulls are slow, because every orientation is nearly
optimal, so the certificate needs most of the hull (a UV sphere of 762 hull vertices: 2.3 s in
12 rounds; 1,742 vertices: 17 s; 1,500 random points on a 12 x 10 x 8 cm ellipsoid: 4.9 s). The
triple family is listed as the triangles of a sparse edge-compatibility graph and the
calipers measure only the silhouette's vertices, so memory stays at tens of MB.

Hand-written because Open3D's port of Jylänki's algorithm (MINIMAL_JYLANKI, 0.20) is not
exact on flat hulls (larger boxes than this module's on 11 of 40 random 10:1 slabs, up to
4.9 times larger on 1000:1 slabs), returns float32 axes, and its other methods are heuristic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from agg_core.directions import fibonacci_directions
from agg_core.errors import AggError

__all__ = ["BoundingBoxError", "OrientedBox", "minimum_volume_box"]


class BoundingBoxError(AggError, ValueError):
    """Points that span no volume (fewer than 4, coplanar, collinear, not finite)."""


@dataclass(frozen=True)
class OrientedBox:
    """center: (3,) m; axes: (3, 3) rows are unit axes, sorted so extents are ascending;
    extents: (3,) full edge lengths (a, b, c) in m."""

    center: np.ndarray
    axes: np.ndarray
    extents: np.ndarray

    @property
    def volume(self) -> float:
        return float(np.prod(self.extents))


# Arc-membership slack (radians-scale): admitting a few extra candidates costs a little time,
# missing one loses exactness, so the tests lean inclusive.
_ARC_SLACK = 1e-9
# A hull with more vertices than this is solved on a growing vertex subset (see module doc).
_DIRECT_LIMIT = 48
_SEED_DIRECTIONS = 32
_SEED_FACETS = 16
_SEED_PER_FACE = 6
_ADDED_PER_FACE = 6
_CERTIFIED_REL = 1e-12
# Orientations measured per numpy batch (bounds memory at batch x vertices x 3 floats).
_BATCH = 2048
# Box-face normals per silhouette batch, and edge rows per compatibility block (bound the
# dense (batch, edges) matrices to a few tens of MB on hulls of thousands of vertices).
_NORMAL_BATCH = 256
_PAIR_ROWS = 512


@dataclass(frozen=True)
class _Hull:
    vertices: np.ndarray      # (V, 3), centred
    face_normals: np.ndarray  # (F, 3) outward unit normals, one per flat facet, and
    face_areas: np.ndarray    #   (F,) each facet's area
    directions: np.ndarray    # (E, 3) unit edge directions
    normal_a: np.ndarray      # (E, 3) the two faces' normals at each edge: the edge's arc on
    normal_b: np.ndarray      #   the Gauss sphere runs from normal_a to normal_b
    ends: np.ndarray          # (E, 2) vertex indices of each edge
    centre: np.ndarray        # (E, 3) unit midpoint of each arc ...
    radius: np.ndarray        # (E,) ... and its half length (rad)


def _hull(points: np.ndarray) -> _Hull:
    hull = ConvexHull(points)
    normals = hull.equations[:, :3] / np.linalg.norm(hull.equations[:, :3], axis=1, keepdims=True)
    # an edge of triangle t lies opposite its k-th corner and is shared with neighbors[t, k]
    t, k = np.nonzero(hull.neighbors >= 0)
    other = hull.neighbors[t, k]
    keep = t < other
    t, k, other = t[keep], k[keep], other[keep]
    ends = np.stack([hull.simplices[t, (k + 1) % 3], hull.simplices[t, (k + 2) % 3]], axis=1)
    normal_a, normal_b = normals[t], normals[other]
    # edges inside a flat facet (triangulation diagonals) support nothing the facet does not
    real = np.einsum("ij,ij->i", normal_a, normal_b) < 1 - 1e-12
    ends, normal_a, normal_b = ends[real], normal_a[real], normal_b[real]
    directions = points[ends[:, 1]] - points[ends[:, 0]]
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    _, first, facet = np.unique(np.round(normals, 9), axis=0, return_index=True, return_inverse=True)
    corners = points[hull.simplices]
    areas = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1) / 2
    order = np.argsort(first)
    centre = normal_a + normal_b
    centre /= np.linalg.norm(centre, axis=1, keepdims=True)
    radius = np.arccos(np.clip(np.einsum("ij,ij->i", normal_a, normal_b), -1, 1)) / 2
    return _Hull(vertices=points, face_normals=normals[first[order]],
                 face_areas=np.bincount(facet.reshape(-1), weights=areas)[order], directions=directions,
                 normal_a=normal_a, normal_b=normal_b, ends=ends, centre=centre, radius=radius)


def _on_arc(hull: _Hull, edges: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Whether each u, a direction on the great circle through the edge's two face normals,
    lies on the minor arc between them (the directions in which that edge supports the
    hull): within the arc's half length of its midpoint."""
    return np.einsum("ij,ij->i", u, hull.centre[edges]) >= np.cos(hull.radius[edges]) - _ARC_SLACK


def _widths(vertices: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Width of `vertices` along each unit direction (M, 3), as one matrix product per batch."""
    out = np.empty(len(directions))
    for start in range(0, len(directions), _BATCH):
        projected = directions[start:start + _BATCH] @ vertices.T
        out[start:start + _BATCH] = projected.max(axis=1) - projected.min(axis=1)
    return out


def _volumes(vertices: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Box volume of `vertices` in each orientation of axes (M, 3, 3) (rows are axes)."""
    return np.prod(_widths(vertices, axes.reshape(-1, 3)).reshape(-1, 3), axis=1)


def _face_boxes(hull: _Hull, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Families 1 and 2: for each box-face normal u, the boxes whose second axis is flush with
    an edge on the silhouette seen along u (the rotating-calipers candidates of the hull's
    projection). Returns (volumes (M,), axes (M, 3, 3))."""
    width = _widths(hull.vertices, normals)
    volumes, axes = [], []
    # The projection's outline is the projection of the silhouette, so the in-plane widths
    # need only the silhouette's vertices: a few per cent of a large hull's.
    for start in range(0, len(normals), _NORMAL_BATCH):
        batch = normals[start:start + _NORMAL_BATCH]
        silhouette = (batch @ hull.normal_a.T) * (batch @ hull.normal_b.T) <= _ARC_SLACK    # (K, E)
        k, e = np.nonzero(silhouette)
        u, d = batch[k], hull.directions[e]
        along = d - np.einsum("ij,ij->i", d, u)[:, None] * u
        length = np.linalg.norm(along, axis=1)
        ok = length > 1e-9          # an edge seen end-on projects to a point, not a side
        k, e, u, along = k[ok], e[ok], u[ok], along[ok] / length[ok, None]
        if not len(k):
            continue
        # each normal's silhouette vertices, padded (with its first) to a common count
        on_outline = np.zeros((len(batch), len(hull.vertices)), dtype=bool)
        on_outline[k[:, None], hull.ends[e]] = True
        counts = on_outline.sum(axis=1)
        rows, columns = np.nonzero(on_outline)
        slot = np.arange(len(rows)) - np.repeat(np.cumsum(counts) - counts, counts)
        padded = np.zeros((len(batch), counts.max()), dtype=np.intp)
        padded[:] = np.where(counts > 0, columns[np.minimum(np.cumsum(counts) - counts, len(columns) - 1)], 0)[:, None]
        padded[rows, slot] = columns
        outline = hull.vertices[padded]                                                 # (K, P, 3)
        third = np.cross(u, along)
        sides = np.empty((len(k), 2))
        for first in range(0, len(k), _BATCH):
            part = slice(first, first + _BATCH)
            points = outline[k[part]]
            for column, direction in enumerate((along[part], third[part])):
                projected = np.einsum("ipj,ij->ip", points, direction)
                sides[part, column] = projected.max(axis=1) - projected.min(axis=1)
        volumes.append(width[start + k] * sides[:, 0] * sides[:, 1])
        axes.append(np.stack([u, along, third], axis=1))
    if not volumes:
        return np.empty(0), np.empty((0, 3, 3))
    return np.concatenate(volumes), np.concatenate(axes)


def _opposite_edge_normals(hull: _Hull) -> np.ndarray:
    """Family 2: normals u = d_i x d_j with edge i supporting u and edge j supporting -u."""
    # edge j can support -u only if its arc's cap meets the antipode of edge i's cap
    cosine = hull.centre @ hull.centre.T
    reach = np.cos(np.minimum(hull.radius[:, None] + hull.radius[None, :] + 1e-6, np.pi))
    i, j = np.nonzero(np.triu(-cosine >= reach, 1))
    cross = np.cross(hull.directions[i], hull.directions[j])
    length = np.linalg.norm(cross, axis=1)
    ok = length > 1e-9              # parallel edges fix no normal
    i, j, u = i[ok], j[ok], cross[ok] / length[ok, None]
    u *= np.where(np.einsum("ij,ij->i", u, hull.centre[i]) >= 0, 1.0, -1.0)[:, None]
    valid = _on_arc(hull, i, u) & _on_arc(hull, j, -u)
    return u[valid]


def _compatible_pairs(hull: _Hull) -> tuple[np.ndarray, np.ndarray]:
    """Edge pairs i < j that can support orthogonal box faces, as CSR (indptr, indices of j)."""
    # Edges i and j can (u1 on arc i, u2 on arc j, u1 . u2 = 0) iff some great circle _|_ u1
    # crosses arc j, i.e. (u1 . a_j)(u1 . b_j) <= 0 somewhere on arc i. Each factor is a
    # sinusoid along arc i with at most one zero there (the arc is shorter than a half turn),
    # so that holds iff it holds at an end of arc i, or both factors change sign along it.
    a, b = hull.normal_a, hull.normal_b
    count, slack = len(a), _ARC_SLACK
    rows, columns = [], []
    for start in range(0, count, _PAIR_ROWS):
        p0, q0 = a[start:start + _PAIR_ROWS] @ a.T, a[start:start + _PAIR_ROWS] @ b.T
        p1, q1 = b[start:start + _PAIR_ROWS] @ a.T, b[start:start + _PAIR_ROWS] @ b.T
        compatible = (p0 * q0 <= slack) | (p1 * q1 <= slack) | ((p0 * p1 <= slack) & (q0 * q1 <= slack))
        i, j = np.nonzero(compatible)
        i += start
        later = j > i
        rows.append(i[later])
        columns.append(j[later])
    rows, columns = np.concatenate(rows), np.concatenate(columns)
    return np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=count))]), columns


def _edge_triple_axes(hull: _Hull) -> np.ndarray:
    """Family 3: orthonormal u1, u2, u3 with edge k supporting u_k for three edges (M, 3, 3)."""
    count = len(hull.directions)
    if count < 3:
        return np.empty((0, 3, 3))
    # triples i < j < k pairwise compatible: the triangles of the compatibility graph, listed
    # as k in the later neighbours of j (CSR rows), kept where (i, k) is compatible too
    indptr, later = _compatible_pairs(hull)
    first = np.repeat(np.arange(count), np.diff(indptr))
    pair_key = first * count + later                   # sorted: rows ascend, columns ascend per row
    triples = []
    for start in range(0, len(first), _BATCH):
        i, j = first[start:start + _BATCH], later[start:start + _BATCH]
        degree = indptr[j + 1] - indptr[j]
        offsets = np.repeat(indptr[j] - np.cumsum(degree) + degree, degree) + np.arange(degree.sum())
        i, j, k = np.repeat(i, degree), np.repeat(j, degree), later[offsets]
        key = i * count + k
        found = np.searchsorted(pair_key, key)
        keep = pair_key[np.minimum(found, len(pair_key) - 1)] == key
        triples.append((i[keep], j[keep], k[keep]))
    if not triples:
        return np.empty((0, 3, 3))
    return _solve_triples(hull, *(np.concatenate(part) for part in zip(*triples)))


def _unit(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    length = np.linalg.norm(vectors, axis=1)
    return vectors / np.where(length > 0, length, 1.0)[:, None], length


def _supporting(hull: _Hull, edges: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """u (on the great circle of each edge's arc) turned to the arc's side, and whether it
    lies on the arc (an arc shorter than a half turn lies in its midpoint's hemisphere)."""
    turned = u * np.where(np.einsum("ij,ij->i", u, hull.centre[edges]) >= 0, 1.0, -1.0)[:, None]
    return turned, _on_arc(hull, edges, turned)


def _solve_triples(hull: _Hull, i: np.ndarray, j: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Orientations with u1 _|_ d_i, u2 _|_ d_j, u3 _|_ d_k: with u2 ~ u1 x d_j and u3 ~ u1 x d_k,
    orthogonality is (u1.d_j)(u1.d_k) = d_j.d_k, a quadratic form in u1 on the circle _|_ d_i."""
    directions = hull.directions
    helper = np.where(np.abs(directions[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    basis_a, _ = _unit(np.cross(directions, helper))
    basis_b = np.cross(directions, basis_a)
    on_a, on_b, cosines = basis_a @ directions.T, basis_b @ directions.T, directions @ directions.T
    a2, b2, a3, b3, d23 = on_a[i, j], on_b[i, j], on_a[i, k], on_b[i, k], cosines[j, k]
    # P c^2 + Q c s + R s^2 = 0 in (c, s) = (cos, sin) of u1's angle; its two null
    # directions are (q, P) and (R, q) with q = -(Q + sign(Q) sqrt(Q^2 - 4 P R)) / 2
    # (the cancellation-free form of the quadratic's roots)
    quad_p, quad_q, quad_r = a2 * a3 - d23, a2 * b3 + a3 * b2, b2 * b3 - d23
    discriminant = quad_q**2 - 4 * quad_p * quad_r
    q = -(quad_q + np.where(quad_q >= 0, 1.0, -1.0) * np.sqrt(np.clip(discriminant, 0, None))) / 2
    out = []
    for c, s in ((q, quad_p), (quad_r, q)):
        cs, norm = _unit(np.stack([c, s], axis=1))
        # no real root, or a vanishing form (a family whose ends the other families hold)
        keep = np.flatnonzero((discriminant >= 0) & (norm > 1e-12))
        ii, jj, kk = i[keep], j[keep], k[keep]
        u1, valid = _supporting(hull, ii, cs[keep, :1] * basis_a[ii] + cs[keep, 1:] * basis_b[ii])
        u1, jj, kk = u1[valid], jj[valid], kk[valid]
        u2, n2 = _unit(np.cross(u1, directions[jj]))
        u2, valid = _supporting(hull, jj, u2)
        valid &= n2 > 1e-9
        u1, u2, kk = u1[valid], u2[valid], kk[valid]
        u3, n3 = _unit(np.cross(u1, directions[kk]))
        _, valid = _supporting(hull, kk, u3)
        valid &= n3 > 1e-9
        out.append(np.stack([u1[valid], u2[valid], np.cross(u1[valid], u2[valid])], axis=1))
    return np.concatenate(out)


def _exact_axes(points: np.ndarray) -> np.ndarray:
    """Axes (3, 3) of the minimum box of `points` (centred, full-dimensional), by the three
    families in the module docstring."""
    hull = _hull(points)
    normals = np.concatenate([hull.face_normals, _opposite_edge_normals(hull)])
    # parallel edges (prisms, boxes) give the same normal many times over
    _, first = np.unique(np.round(normals, 12), axis=0, return_index=True)
    face_volumes, face_axes = _face_boxes(hull, normals[np.sort(first)])
    triple_axes = _edge_triple_axes(hull)
    volumes = np.concatenate([face_volumes, _volumes(hull.vertices, triple_axes)])
    return np.concatenate([face_axes, triple_axes])[int(np.argmin(volumes))]


def _add_farthest(chosen: np.ndarray, projected: np.ndarray, count: int,
                  low: np.ndarray | None = None, high: np.ndarray | None = None) -> None:
    """Mark in `chosen` the `count` vertices farthest out along each of the six face
    directions of `projected` (V, 3); with low/high, only those beyond them."""
    for axis in range(3):
        for sign, bound in ((1.0, None if high is None else high[axis]), (-1.0, None if low is None else -low[axis])):
            reach = sign * projected[:, axis]
            order = np.argsort(-reach)[:count]
            chosen[order if bound is None else order[reach[order] > bound]] = True


def _certified_axes(vertices: np.ndarray) -> tuple[np.ndarray, int]:
    """The exact box of a hull from a growing subset of its vertices (see module doc):
    (axes (3, 3), rounds taken)."""
    if len(vertices) <= _DIRECT_LIMIT:
        return _exact_axes(vertices), 1
    chosen = np.zeros(len(vertices), dtype=bool)
    chosen[np.argmax(vertices @ fibonacci_directions(_SEED_DIRECTIONS).T, axis=0)] = True
    # and the vertices nearest the faces of a good first guess (the best box flush with one
    # of the largest facets): they are the likeliest to touch the minimum box
    hull = _hull(vertices)
    largest = np.argsort(-hull.face_areas)[:_SEED_FACETS]
    guess_volumes, guess_axes = _face_boxes(hull, hull.face_normals[largest])
    _add_farthest(chosen, vertices @ guess_axes[int(np.argmin(guess_volumes))].T, _SEED_PER_FACE)
    for rounds in range(1, len(vertices) + 1):
        subset = vertices[chosen]
        if chosen.sum() > len(vertices) / 2:
            return _exact_axes(vertices), rounds     # rounds cost more than the whole hull now
        try:
            axes = _exact_axes(subset)
        except QhullError:          # a flat seed: solve the whole hull at once
            return _exact_axes(vertices), rounds
        projected = vertices @ axes.T
        in_subset = subset @ axes.T
        sub_low, sub_high = in_subset.min(axis=0), in_subset.max(axis=0)
        lower_bound = float(np.prod(sub_high - sub_low))
        upper_bound = float(np.prod(np.ptp(projected, axis=0)))
        if upper_bound <= lower_bound * (1 + _CERTIFIED_REL):
            return axes, rounds
        # beyond each of the six faces, the farthest few: they move the bound most
        _add_farthest(chosen, projected, _ADDED_PER_FACE, sub_low, sub_high)
    raise AssertionError("unreachable: the subset grows every round")


def minimum_volume_box(points: np.ndarray) -> OrientedBox:
    """Minimum-volume oriented bounding box of points (m): exact on their convex hull.

    points: (N, 3) float, N >= 4, finite, not all coplanar. Returns the box with axes as rows
    sorted so that extents (a <= b <= c) ascend.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 4:
        raise BoundingBoxError(f"need (N>=4, 3) points for a bounding box, got {points.shape}")
    if not np.isfinite(points).all():
        raise BoundingBoxError("points contain NaN or Inf")
    origin = points.mean(axis=0)
    centred = points - origin
    try:
        vertices = centred[ConvexHull(centred).vertices]
    except Exception as error:
        raise BoundingBoxError(f"points are degenerate (coplanar or collinear): {error}") from None
    axes, _ = _certified_axes(vertices)
    projected = vertices @ axes.T
    low, high = projected.min(axis=0), projected.max(axis=0)
    extents = high - low
    order = np.argsort(extents)
    return OrientedBox(center=origin + ((low + high) / 2.0) @ axes, axes=axes[order], extents=extents[order])
