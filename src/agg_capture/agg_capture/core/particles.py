"""Particle library: procedural crushed-rock meshes and imported real meshes (seed ch. 6-7).

A procedural rock is the intersection of half-spaces: tangent planes of an ellipsoid with
the target principal dimensions (the rounded, unbroken parts) and 6-14 fracture planes cut
to random depths (the flat, angular crushed faces). Its surface is then subdivided and
displaced along the normals by smooth seeded noise (bumps, shallow concavities, rough
texture), so rocks are angular and faceted rather than blobs, and watertight by
construction. Levels of detail come from quadric decimation (Open3D).

Size categories follow the seed's individual-aggregate study (table "Flat and Elongated
Ratios (3D FER) for Different Riprap Categories"): RR3 3-6 in., RR4 5-16 in., RR5 16-26 in.,
with their 3D FER minimum, median and maximum; a ballast category (AREMA No. 4, 0.75-2.5 in.)
is added. The size of a rock is its intermediate dimension b (what a square sieve opening
passes).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import open3d as o3d
from agg_core.directions import fibonacci_directions
from agg_core.errors import AggError
from agg_core.morphology3d import Morphology3D, is_closed, morphology_of_mesh
from agg_core.units import INCH_M, WATER_DENSITY_KG_M3
from scipy.spatial import ConvexHull, HalfspaceIntersection

__all__ = [
    "CATEGORIES",
    "SEED_FER_TABLE",
    "format_library_summary",
    "library_summary",
    "LOD_FACES",
    "MeshError",
    "Particle",
    "SizeCategory",
    "generate_library",
    "generate_particle",
    "load_particle_mesh",
]

LOD_FACES = (2000, 1000, 500)
_TANGENT_PLANES = 30      # fewer tangent planes: more faceted, angular bodies
_FER_GAIN = 1.6           # body FER - 1 relative to the target FER - 1 (calibrated on the library)
_SPHERICITY_RANGE = (0.70, 0.85)   # the seed's library: crushed rocks, 0.70-0.85
_MAX_TRIES = 25


class MeshError(AggError, ValueError):
    """A mesh that cannot be a particle: open, degenerate, or of an absurd size."""


@dataclass(frozen=True)
class SizeCategory:
    """Intermediate dimension range (m) and the 3D FER distribution of a category."""

    name: str
    min_size_m: float
    max_size_m: float
    fer_min: float
    fer_median: float
    fer_max: float

    def __post_init__(self) -> None:
        if not 0 < self.min_size_m < self.max_size_m:
            raise ValueError(f"category {self.name}: need 0 < min_size_m < max_size_m")
        if not 1.0 <= self.fer_min <= self.fer_median <= self.fer_max:
            raise ValueError(f"category {self.name}: need 1 <= fer_min <= fer_median <= fer_max")


CATEGORIES: dict[str, SizeCategory] = {
    "RR3": SizeCategory("RR3", 3 * INCH_M, 6 * INCH_M, 1.55, 1.97, 3.26),
    "RR4": SizeCategory("RR4", 5 * INCH_M, 16 * INCH_M, 1.24, 1.89, 2.94),
    "RR5": SizeCategory("RR5", 16 * INCH_M, 26 * INCH_M, 1.27, 1.55, 1.90),
    "ballast": SizeCategory("ballast", 0.75 * INCH_M, 2.5 * INCH_M, 1.30, 1.85, 3.00),
}


@dataclass
class Particle:
    """One rock. vertices: (N, 3) float64 m, centred at the vertex centroid; faces: (M, 3)."""

    particle_id: str
    category: str
    vertices: np.ndarray
    faces: np.ndarray
    morphology: Morphology3D
    specific_gravity: float
    lods: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    source: str = "procedural"

    @property
    def mass_kg(self) -> float:
        return self.morphology.volume_m3 * self.specific_gravity * WATER_DENSITY_KG_M3

    def lod(self, faces: int) -> tuple[np.ndarray, np.ndarray]:
        """The level of detail with at most `faces` faces closest to it (LOD0 if none)."""
        fitting = [n for n in self.lods if n <= faces]
        return self.lods[max(fitting)] if fitting else (self.vertices, self.faces)


def _sample_fer(category: SizeCategory, rng: np.random.Generator) -> float:
    """Log-normal with the category's median, truncated to its [min, max] (rejection)."""
    log_median = np.log(category.fer_median)
    spread = max(np.log(category.fer_max) - log_median, log_median - np.log(category.fer_min)) / 2.2
    for _ in range(1000):
        value = float(np.exp(rng.normal(log_median, spread)))
        if category.fer_min <= value <= category.fer_max:
            return value
    return category.fer_median


def _polytope(semi_axes: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Convex rock body: ellipsoid tangent half-spaces plus fracture cuts."""
    tangents = fibonacci_directions(_TANGENT_PLANES)
    tangents = tangents @ _random_rotation(rng).T
    cuts = rng.normal(size=(int(rng.integers(6, 15)), 3))
    normals = np.vstack([tangents, cuts / np.linalg.norm(cuts, axis=1, keepdims=True)])
    support = np.sqrt(((normals * semi_axes) ** 2).sum(axis=1))   # ellipsoid support function
    depth = np.zeros(len(normals))
    depth[len(tangents):] = rng.uniform(0.05, 0.35, size=len(cuts))
    offsets = support * (1 - depth)
    halfspaces = np.hstack([normals, -offsets[:, None]])          # n . x - d <= 0
    corners = HalfspaceIntersection(halfspaces, np.zeros(3)).intersections
    hull = ConvexHull(corners)
    faces = hull.simplices.copy()
    # orient outwards
    centre = corners.mean(axis=0)
    a, b, c = (corners[faces[:, i]] for i in range(3))
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - centre) < 0
    faces[inward] = faces[inward][:, ::-1]
    return corners, faces


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _smooth_noise(points: np.ndarray, size: float, rng: np.random.Generator, *, terms: int,
                  wavelength: float, amplitude: float) -> np.ndarray:
    """Sum of random plane waves: smooth, seeded 3D noise. points: (N, 3) m -> (N,) m."""
    directions = rng.normal(size=(terms, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    frequencies = 2 * np.pi / (wavelength * size * rng.uniform(0.7, 1.4, size=terms))
    phases = rng.uniform(0, 2 * np.pi, size=terms)
    waves = np.sin(points @ (directions * frequencies[:, None]).T + phases)
    return amplitude * size * waves.sum(axis=1) / np.sqrt(terms)


def _to_open3d(vertices: np.ndarray, faces: np.ndarray) -> o3d.geometry.TriangleMesh:
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(faces))


def _decimate(mesh: o3d.geometry.TriangleMesh, faces: int) -> tuple[np.ndarray, np.ndarray]:
    simple = mesh.simplify_quadric_decimation(target_number_of_triangles=faces)
    simple.remove_degenerate_triangles()
    simple.remove_unreferenced_vertices()
    return np.asarray(simple.vertices).copy(), np.asarray(simple.triangles).copy()


def generate_particle(category: SizeCategory | str, rng: np.random.Generator, *, particle_id: str = "rock",
                      specific_gravity: float = 2.65, faces: int = LOD_FACES[0]) -> Particle:
    """One procedural crushed rock of `category`, deterministic for a given rng state.

    Candidates whose measured 3D FER falls outside the category's range, or whose
    sphericity is outside that of crushed rock, are drawn again (at most 25 times)."""
    category = CATEGORIES[category] if isinstance(category, str) else category
    particle = None
    for _ in range(_MAX_TRIES):
        particle = _candidate(category, rng, particle_id, specific_gravity, faces)
        m = particle.morphology
        if (category.fer_min <= m.flat_elongated_ratio <= category.fer_max
                and _SPHERICITY_RANGE[0] <= m.sphericity <= _SPHERICITY_RANGE[1]
                and category.min_size_m <= m.intermediate_dimension_m <= category.max_size_m):
            return particle
    return particle


def _candidate(category: SizeCategory, rng: np.random.Generator, particle_id: str, specific_gravity: float,
               faces: int) -> Particle:
    fer = _sample_fer(category, rng)
    size = float(np.exp(rng.uniform(np.log(category.min_size_m), np.log(category.max_size_m))))
    # fracture cuts shorten the long axis most: aim the body's FER higher so that the
    # measured FER (of the minimum-volume box) follows the category's distribution
    body_fer = 1 + (fer - 1) * _FER_GAIN
    b_over_a = body_fer ** rng.uniform(0.3, 0.7)
    dims = np.array([1.0, b_over_a, body_fer]) * size / b_over_a   # a, b, c with b = size
    # cuts remove some of each axis: start a little larger so the final b stays in range
    vertices, triangles = _polytope(dims / 2 * 1.12, rng)
    mesh = _to_open3d(vertices, triangles)
    while len(mesh.triangles) < 4 * faces:
        mesh = mesh.subdivide_midpoint(1)
    mesh.remove_duplicated_vertices()
    mesh.compute_vertex_normals()
    points = np.asarray(mesh.vertices)
    normals = np.asarray(mesh.vertex_normals)
    displacement = (_smooth_noise(points, size, rng, terms=6, wavelength=0.9, amplitude=0.035)
                    + _smooth_noise(points, size, rng, terms=12, wavelength=0.25, amplitude=0.008)
                    + _smooth_noise(points, size, rng, terms=16, wavelength=0.06, amplitude=0.0015))
    mesh.vertices = o3d.utility.Vector3dVector(points + normals * displacement[:, None])
    lods = {}
    for count in sorted({faces, *[n for n in LOD_FACES if n < faces]}, reverse=True):
        v, f = _decimate(mesh, count)
        lods[len(f)] = (v, f)
    top_vertices, top_faces = lods[max(lods)]
    centroid = top_vertices.mean(axis=0)
    lods = {n: (v - centroid, f) for n, (v, f) in lods.items()}
    top_vertices, top_faces = lods[max(lods)]
    if not is_closed(top_faces):
        raise MeshError(f"{particle_id}: generated mesh is not closed (decimation failed)")
    return Particle(particle_id=particle_id, category=category.name, vertices=top_vertices, faces=top_faces,
                    morphology=morphology_of_mesh(top_vertices, top_faces), specific_gravity=specific_gravity,
                    lods=lods)


def generate_library(counts: dict[str, int], seed: int, *, specific_gravity: float = 2.65,
                     categories: dict[str, SizeCategory] | None = None) -> list[Particle]:
    """`counts[category]` rocks per category; rock i of a category depends only on (seed,
    category, i), so adding rocks never changes the ones already made."""
    table = {**CATEGORIES, **(categories or {})}
    particles = []
    for name, count in counts.items():
        if name not in table:
            raise AggError(f"unknown size category {name!r} (known: {', '.join(table)})")
        for index in range(count):
            rng = np.random.default_rng([seed, index, *map(ord, name)])
            particles.append(generate_particle(table[name], rng, particle_id=f"{name}_{index:04d}",
                                               specific_gravity=specific_gravity))
    return particles


def load_particle_mesh(path: str | Path, *, category: str = "imported", specific_gravity: float = 2.65,
                       scale: float = 1.0, max_size_m: float = 5.0) -> Particle:
    """A real rock mesh (OBJ, PLY, STL) in metres (times `scale`), re-centred at its vertex
    centroid, with LODs. MeshError names the file and the reason when it is unusable."""
    path = Path(path)
    if not path.is_file():
        raise MeshError(f"{path}: no such mesh file")
    if path.suffix.lower() not in (".obj", ".ply", ".stl", ".off", ".gltf", ".glb"):
        raise MeshError(f"{path}: unsupported mesh format {path.suffix!r} (OBJ, PLY, STL, OFF, glTF)")
    mesh = o3d.io.read_triangle_mesh(str(path))
    if len(mesh.triangles) < 4:
        raise MeshError(f"{path}: no triangles (not a mesh, or an empty one)")
    mesh.remove_duplicated_vertices()
    mesh.remove_degenerate_triangles()
    mesh.remove_unreferenced_vertices()
    vertices = np.asarray(mesh.vertices) * scale
    faces = np.asarray(mesh.triangles)
    if not np.isfinite(vertices).all():
        raise MeshError(f"{path}: vertices contain NaN or Inf")
    extent = float(np.ptp(vertices, axis=0).max())
    if extent <= 1e-4:
        raise MeshError(f"{path}: degenerate, its largest extent is {extent:g} m")
    if extent > max_size_m:
        raise MeshError(f"{path}: {extent:.3g} m across, larger than max_size_m={max_size_m:g} "
                        "(wrong units? pass scale=0.001 for millimetres)")
    if not is_closed(faces):
        raise MeshError(f"{path}: mesh is not watertight (edges not shared by exactly two faces)")
    vertices = vertices - vertices.mean(axis=0)
    mesh = _to_open3d(vertices, faces)
    lods = {len(faces): (vertices, faces)}
    for count in LOD_FACES:
        if count < len(faces):
            v, f = _decimate(mesh, count)
            lods[len(f)] = (v, f)
    morphology = morphology_of_mesh(vertices, faces)
    return Particle(particle_id=path.stem, category=category, vertices=vertices, faces=faces, morphology=morphology,
                    specific_gravity=specific_gravity, lods=lods, source=str(path))


# The seed's table "Flat and Elongated Ratios (3D FER) for Different Riprap Categories":
# category -> (particles, min, max, median, average)
SEED_FER_TABLE = {"RR3": (40, 1.55, 3.26, 1.97, 2.16), "RR4": (40, 1.24, 2.94, 1.89, 1.94),
                  "RR5": (5, 1.27, 1.90, 1.55, 1.56)}


def library_summary(particles: list[Particle]) -> list[dict]:
    """Per category: count, 3D FER min/median/max/mean, sphericity range, size and mass ranges,
    beside the seed's FER statistics where it has them."""
    rows = []
    for name in dict.fromkeys(p.category for p in particles):
        group = [p for p in particles if p.category == name]
        fer = np.array([p.morphology.flat_elongated_ratio for p in group])
        sphericity = np.array([p.morphology.sphericity for p in group])
        size = np.array([p.morphology.intermediate_dimension_m for p in group])
        mass = np.array([p.mass_kg for p in group])
        row = {"category": name, "count": len(group), "fer_min": fer.min(), "fer_median": float(np.median(fer)),
               "fer_max": fer.max(), "fer_mean": fer.mean(), "sphericity_min": sphericity.min(),
               "sphericity_max": sphericity.max(), "size_min_in": size.min() / INCH_M, "size_max_in": size.max() / INCH_M,
               "mass_min_kg": mass.min(), "mass_max_kg": mass.max()}
        if name in SEED_FER_TABLE:
            count, low, high, median, mean = SEED_FER_TABLE[name]
            row.update(seed_count=count, seed_fer_min=low, seed_fer_max=high, seed_fer_median=median, seed_fer_mean=mean)
        rows.append(row)
    return rows


def format_library_summary(rows: list[dict]) -> str:
    lines = [f"{'category':9} {'n':>4} {'3D FER min/med/max (mean)':>27} {'seed min/med/max (mean)':>25} "
             f"{'sphericity':>11} {'b (in.)':>12} {'mass (kg)':>15}"]
    for r in rows:
        ours = f"{r['fer_min']:.2f}/{r['fer_median']:.2f}/{r['fer_max']:.2f} ({r['fer_mean']:.2f})"
        seed = (f"{r['seed_fer_min']:.2f}/{r['seed_fer_median']:.2f}/{r['seed_fer_max']:.2f} ({r['seed_fer_mean']:.2f})"
                if "seed_fer_min" in r else "-")
        sphericity = f"{r['sphericity_min']:.2f}-{r['sphericity_max']:.2f}"
        size = f"{r['size_min_in']:.1f}-{r['size_max_in']:.1f}"
        mass = f"{r['mass_min_kg']:.2f}-{r['mass_max_kg']:.1f}"
        lines.append(f"{r['category']:9} {r['count']:4d} {ours:>27} {seed:>25} {sphericity:>11} {size:>12} {mass:>15}")
    return "\n".join(lines)
