"""Bulk volume and tonnage of a stockpile from its cloud, as WebODM, Pix4D and CloudCompare
give them: a base surface (a plane fitted to the ground around the pile, to its lowest
points, or through a user's polygon), the pile's top surface as a 2.5D height map of
`cell_m` cells over that base (each cell the mean, median or highest of its points, or, for
scans whose scanner positions are known, the height of the scanned surface itself; cells
without points inside the pile, or inside the polygon, interpolated from the cells around
them), and the volume above the base; tonnage from a bulk density, or from the rock's
specific gravity and the pile's porosity.

Pure: numpy arrays in (N, 3, m), results out; `agg volume` reads the clouds and draws.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from matplotlib.path import Path as PolygonPath
from scipy.interpolate import griddata
from scipy.ndimage import binary_fill_holes, binary_propagation

from agg_core.cloudprep import ground_plane
from agg_core.units import CUBIC_YARD_M3, INCH_M, SQUARE_FOOT_M2, US_SHORT_TON_KG, WATER_DENSITY_KG_M3

__all__ = ["BASES", "CELL_HEIGHTS", "PileVolume", "SurfaceSettings", "bulk_density", "describe_volume", "pile_volume"]

BASES = ("plane", "lowest", "polygon")
CELL_HEIGHTS = ("median", "mean", "max", "surface")

@dataclass(frozen=True)
class SurfaceSettings:
    """cell_height "surface"'s three lengths, chosen on the validation piles at rest (`agg eval
    volume --dataset data/piles_val_clear`, results.md) for scanners whose rays land a few cm
    apart on the pile; a rig with sparser rays (a survey scanner tens of metres off) needs a
    longer max_edge_m, a noisier one a longer layer_gap_m."""

    #: each scanner's points are triangulated as it saw them, neighbours in its view; a triangle
    #: with an edge longer than this spans a jump in range
    max_edge_m: float = 0.10
    #: a triangle another scanner's ray passes through, more than this short of that ray's own
    #: return, is not surface (the ray saw past it): visibility-based fusion (Merrell et al. 2007)
    free_space_margin_m: float = 0.01
    #: the scanners' surfaces under a point of the grid, highest first: those following each
    #: other within this gap are one surface, seen through range noise, and are averaged (the
    #: highest alone is biased up by the noise: the top of 15 noisy copies of the ground)
    layer_gap_m: float = 0.02

    def __post_init__(self):
        for name in ("max_edge_m", "free_space_margin_m", "layer_gap_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"surface {name} {value!r}: a length in m above 0")


#: vertical samples per cell side for cell_height "surface"
SURFACE_SAMPLES_PER_CELL = 4
#: samples cast per scanner at a time (memory: 4 bytes each per scanner)
SURFACE_SAMPLES_PER_BLOCK = 2_000_000


@dataclass
class PileVolume:
    volume_m3: float
    footprint_m2: float              # area of the cells above the base by more than min_height_m
    max_height_m: float
    cell_m: float
    base: str
    plane: np.ndarray                # (a, b, c, d): a x + b y + c z + d = 0, unit normal up
    heights: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0)))   # (rows, cols) m; NaN outside
    origin_xy: tuple[float, float] = (0.0, 0.0)     # of the grid, in the base plane's frame
    filled_cells: int = 0            # empty cells inside the pile given their neighbours' height
    points: int = 0

    def tonnage_kg(self, bulk_density_kg_m3: float) -> float:
        return self.volume_m3 * bulk_density_kg_m3


def describe_volume(volume_m3: float, footprint_m2: float, max_height_m: float, *, base: str, cell_m: float,
                    bulk_density_kg_m3: float | None = None, units: str = "si") -> str:
    """One line for people: the volume above the base, the grid, footprint and height, and
    the tonnage with a bulk density; `units` "si" (m^3, m^2, m, t) or "us" (yd^3, ft^2, in.,
    US short tons)."""
    if units == "us":
        size = (f"{volume_m3 / CUBIC_YARD_M3:.4g} yd^3", f"{footprint_m2 / SQUARE_FOOT_M2:.4g} ft^2",
                f"{max_height_m / INCH_M:.3g} in.")
    else:
        size = f"{volume_m3:.4g} m^3", f"{footprint_m2:.4g} m^2", f"{max_height_m:.3g} m"
    line = (f"bulk volume {size[0]} above the {base} base ({cell_m * 1000:g} mm cells), footprint {size[1]}, "
            f"highest {size[2]}")
    if bulk_density_kg_m3 is not None and np.isfinite(bulk_density_kg_m3):
        mass = volume_m3 * bulk_density_kg_m3
        tonnage = f"{mass / US_SHORT_TON_KG:.4g} US tons" if units == "us" else f"{mass / 1000:.4g} t"
        line += f"; tonnage {tonnage} at a bulk density of {bulk_density_kg_m3:.0f} kg/m^3"
    return line


def bulk_density(*, bulk_density_kg_m3: float | None = None, specific_gravity: float | None = None,
                 porosity: float | None = None) -> float:
    """The pile's bulk density: given, or Gs x water x (1 - porosity)."""
    if bulk_density_kg_m3 is not None:
        if not bulk_density_kg_m3 > 0:
            raise ValueError(f"bulk density {bulk_density_kg_m3}: must be positive")
        return float(bulk_density_kg_m3)
    if specific_gravity is None or porosity is None:
        raise ValueError("give a bulk density, or a specific gravity and a porosity")
    if not specific_gravity > 0 or not 0 <= porosity < 1:
        raise ValueError(f"specific gravity {specific_gravity} (> 0) and porosity {porosity} (0 to 1)")
    return float(specific_gravity * WATER_DENSITY_KG_M3 * (1.0 - porosity))


#: a plane with more than this share of the points beneath it is a face of the pile (the rock
#: tops of a pile of large rocks that hides most of the ground), not the ground
_BENEATH_SHARE = 0.1


def _ground_under_the_pile(xyz: np.ndarray, distance_m: float, seed: int) -> np.ndarray | None:
    """(a, b, c, d) of the ground: the dominant plane (RANSAC), or, while many points lie
    beneath it, the dominant plane of those below that is parallel to it (within 10 degrees)
    and holds at least 2% of the cloud, so that a pile of large rocks showing little ground
    is measured from the ground and not from its own tops (up to three steps down)."""
    found = ground_plane(xyz, distance_m, seed=seed)
    if found is None:
        return None
    plane = np.array([*found[0], found[1]])
    for _ in range(3):
        below = xyz[xyz @ plane[:3] + plane[3] < -distance_m]
        if len(below) <= _BENEATH_SHARE * len(xyz):
            break
        lower = ground_plane(below, distance_m, seed=seed)
        if lower is None or lower[2] < max(100, 0.02 * len(xyz)) or float(lower[0] @ plane[:3]) < np.cos(np.radians(10)):
            break
        plane = np.array([*lower[0], lower[1]])
    return plane


def _refit_to_inliers(xyz: np.ndarray, plane: np.ndarray, distance_m: float, rounds: int = 20) -> np.ndarray:
    """RANSAC's plane is three points' plane, and which three can change with the timing of
    Open3D's threads (the bundled orbit's volume moved 0.2 points between two runs): refit by
    least squares to all its inliers until they stop changing, so every run ends on the same
    plane."""
    inliers = None
    for _ in range(rounds):
        now = np.abs(xyz @ plane[:3] + plane[3]) <= distance_m
        if inliers is not None and np.array_equal(now, inliers):
            break
        inliers = now
        plane = _plane_through(xyz[inliers])
    return plane


def _plane_through(points: np.ndarray) -> np.ndarray:
    """Least-squares plane (a, b, c, d) with c > 0 through points."""
    centre = points.mean(axis=0)
    normal = np.linalg.svd(points - centre, full_matrices=False)[2][-1]
    if normal[2] < 0:
        normal = -normal
    return np.array([*normal, -normal @ centre])


def _frame(plane: np.ndarray) -> np.ndarray:
    """3 x 3 rotation whose rows are the plane's x, y axes and its normal."""
    normal = plane[:3] / np.linalg.norm(plane[:3])
    x_axis = np.cross([0.0, 1.0, 0.0], normal)
    if np.linalg.norm(x_axis) < 1e-6:
        x_axis = np.cross([1.0, 0.0, 0.0], normal)
    x_axis /= np.linalg.norm(x_axis)
    return np.stack([x_axis, np.cross(normal, x_axis), normal])


def pile_volume(xyz: np.ndarray, *, base: str = "plane", cell_m: float = 0.01, polygon_xy=None,
                ground_distance_m: float = 0.01, lowest_fraction: float = 0.25, min_height_m: float | None = None,
                cell_height: str = "mean", viewpoints: np.ndarray | None = None,
                surface: SurfaceSettings = SurfaceSettings(), seed: int = 0) -> PileVolume:
    """The bulk volume of the pile in `xyz` above its base.

    base "plane": the dominant plane (RANSAC, the ground the pile stands on must show around
    it), or the lower parallel plane beneath it when it has many points under it (the tops of
    a pile of large rocks); "lowest": a plane through the lowest `lowest_fraction` of the points per tile of the
    cloud's edge ring (for a pile filling the scan); "polygon": a plane through the points on
    the polygon's edge (x, y vertices in the cloud's frame), the volume counted inside it, every
    cell inside it part of the surface (those without points interpolated). Other bases: cells
    less than `min_height_m` (default: two cells, at least 1 cm) above the base are ground, the
    pile is the region of higher cells, its holes filled, counted only inside `polygon_xy`
    when one is given (the surveyed area: beyond a scan's edge it holds only the sides of rocks
    lying across it). A cell's height is the
    mean of its points (`cell_height` "mean": unbiased by range noise on a top surface, but an
    oblique camera's points on a rock's steep flank pull it down: -10% on perfect depth maps of
    the bundled UAV orbit, `agg eval volume --ideal`), their median (+0.6% there), or their highest
    ("max": the top where a clean scan's cell also holds a rock's flank), or ("surface", LiDAR
    scans: `viewpoints` (N, 3) gives each point's scanner position in the cloud's frame) the
    mean height of the scanned surface over the cell: each scanner's points triangulated as it
    saw them, the triangles other scanners saw through dropped, the highest surface under each
    of SURFACE_SAMPLES_PER_CELL^2 points of the cell averaged over the scanners that saw it (a
    side scanner's points on a rock's flank lie under the rock's top in the same cell and pull
    a cell's median or mean down; its highest point stands for the whole cell across an edge).
    Inside a polygon the volume is net: cells below the base count negative, as a cut-and-fill
    survey counts them."""
    if cell_height not in CELL_HEIGHTS:
        raise ValueError(f"cell height {cell_height!r}: one of {', '.join(CELL_HEIGHTS)}")
    xyz = np.asarray(xyz, float)
    if cell_height == "surface":
        if viewpoints is None:
            raise ValueError("cell height surface needs each point's scanner position (viewpoints; the merged "
                             "cloud's vp_x, vp_y, vp_z fields): use median for a cloud without them")
        viewpoints = np.asarray(viewpoints, float)
        if viewpoints.shape != xyz.shape:
            raise ValueError(f"viewpoints {viewpoints.shape}: one (x, y, z) per point, {xyz.shape}")
    finite = np.isfinite(xyz).all(axis=1)
    if viewpoints is not None:
        finite &= np.isfinite(viewpoints).all(axis=1)
        viewpoints = viewpoints[finite]
        if cell_height == "surface" and len(np.unique(viewpoints, axis=0)) > max(1, finite.sum() // 50):
            raise ValueError(f"{len(np.unique(viewpoints, axis=0))} viewpoints for {finite.sum()} points: cell height "
                             "surface needs scans from fixed scanner positions (a moving scanner's points: use median)")
    xyz = xyz[finite]
    if base not in BASES:
        raise ValueError(f"base {base!r}: one of {', '.join(BASES)}")
    if not cell_m > 0:
        raise ValueError(f"cell {cell_m} m: must be positive")
    if len(xyz) < 100:
        raise ValueError(f"{len(xyz)} points: a pile's volume needs at least 100")
    inside = np.ones(len(xyz), bool)
    if polygon_xy is not None:
        polygon = np.asarray(polygon_xy, float)
        if polygon.ndim != 2 or polygon.shape[1] != 2 or len(polygon) < 3:
            raise ValueError("a polygon needs three or more (x, y) vertices")
        inside = PolygonPath(polygon).contains_points(xyz[:, :2])
        if inside.sum() < 100:
            raise ValueError(f"{inside.sum()} points inside the polygon: need at least 100")
    elif base == "polygon":
        raise ValueError("a polygon needs three or more (x, y) vertices")
    if base == "plane":
        plane = _ground_under_the_pile(xyz, ground_distance_m, seed)
        if plane is None:
            raise ValueError("no ground plane found in the cloud: use base lowest or polygon")
        plane = _refit_to_inliers(xyz, plane, ground_distance_m)
    elif base == "lowest":
        plane = _plane_through(_edge_ring(xyz, lowest_fraction=lowest_fraction))
    else:
        edge = _near_outline(xyz, polygon, max(2 * cell_m, 0.02))
        if len(edge) < 3:
            raise ValueError("no points on the polygon's edge to put the base through")
        plane = _plane_through(edge)
    rotation = _frame(plane)
    local = xyz @ rotation.T
    local[:, 2] += plane[3] / np.linalg.norm(plane[:3])          # height above the plane
    threshold = max(2 * cell_m, 0.01) if min_height_m is None else min_height_m
    lo = local[:, :2].min(axis=0)
    cells = np.floor((local[:, :2] - lo) / cell_m).astype(np.int64)
    shape = tuple(cells.max(axis=0) + 1)
    if cell_height == "surface":
        local_viewpoints = viewpoints @ rotation.T
        local_viewpoints[:, 2] += plane[3] / np.linalg.norm(plane[:3])
        top = _scanned_surface_heights(local, local_viewpoints, lo, shape, cell_m, settings=surface)
    elif cell_height == "max":
        top = np.full(shape, -np.inf)
        np.maximum.at(top, (cells[:, 0], cells[:, 1]), local[:, 2])
    elif cell_height == "median":
        flat = cells[:, 0] * shape[1] + cells[:, 1]
        order = np.lexsort((local[:, 2], flat))              # by cell, then by height
        flat, heights_sorted = flat[order], local[order, 2]
        starts = np.flatnonzero(np.r_[True, flat[1:] != flat[:-1]])
        counts = np.diff(np.r_[starts, len(flat)])
        lower, upper = heights_sorted[starts + (counts - 1) // 2], heights_sorted[starts + counts // 2]
        top = np.full(shape[0] * shape[1], -np.inf)
        top[flat[starts]] = (lower + upper) / 2
        top = top.reshape(shape)
    else:
        sums, counts = np.zeros(shape), np.zeros(shape)
        np.add.at(sums, (cells[:, 0], cells[:, 1]), local[:, 2])
        np.add.at(counts, (cells[:, 0], cells[:, 1]), 1)
        top = np.where(counts > 0, sums / np.maximum(counts, 1), -np.inf)
    observed = np.isfinite(top)
    mask = None
    if polygon_xy is not None:
        centres = lo + (np.indices(shape).reshape(2, -1).T + 0.5) * cell_m
        world_centres = np.column_stack([centres, np.zeros(len(centres))]) @ rotation
        mask = PolygonPath(np.asarray(polygon_xy, float)).contains_points(world_centres[:, :2]).reshape(shape)
    if base == "polygon":
        # every cell inside the polygon is the pile's, as a survey's TIN spans the whole boundary:
        # cells no scanner saw (the shadows behind rocks reach the ground and so are no holes)
        # take the surface interpolated from the cells around them
        region = mask
    else:
        # the pile: cells clearly above the ground, grown out over its rim down to the ground's
        # noise (two standard deviations of the ground cells' heights), holes filled
        core = observed & (top > threshold)
        ground = observed & (np.abs(top) <= threshold)
        noise = 2 * float(np.std(top[ground])) if ground.sum() > 10 else 0.0
        region = binary_fill_holes(binary_propagation(core, mask=observed & (top > noise)))
        if mask is not None:
            region &= mask
    holes = region & ~observed
    heights = np.where(observed, top, np.nan)
    if holes.any() and observed.sum() >= 3:
        known = np.argwhere(observed)
        heights[holes] = griddata(known, top[observed], np.argwhere(holes), method="linear")
        beyond = holes & np.isnan(heights)              # outside the observed cells' hull: the nearest
        if beyond.any():
            heights[beyond] = griddata(known, top[observed], np.argwhere(beyond), method="nearest")
    heights = np.where(region, heights if base == "polygon" else np.clip(heights, 0.0, None), np.nan)
    counted = np.nan_to_num(heights, nan=0.0)
    return PileVolume(volume_m3=float(counted.sum() * cell_m**2), footprint_m2=float(region.sum() * cell_m**2),
                      max_height_m=float(np.nanmax(heights)) if np.isfinite(heights).any() else 0.0, cell_m=cell_m,
                      base=base, plane=plane, heights=heights, origin_xy=(float(lo[0]), float(lo[1])),
                      filled_cells=int(holes.sum()), points=int(inside.sum()))


def _view_triangles(points: np.ndarray, origin: np.ndarray, max_edge_m: float) -> np.ndarray:
    """(T, 3) triangles joining the points one scanner returned to their neighbours in its view:
    a Delaunay triangulation of the rays' directions (a central projection about the scanner's
    mean direction, or azimuth and elevation for a scanner that sees more than a hemisphere),
    which is how the points lay on the surface the scanner saw. By hand: Open3D meshes
    clouds without their viewpoint (ball pivoting, Poisson), which bridges what one scanner
    could not see with what another did."""
    from scipy.spatial import Delaunay, QhullError

    rays = points - origin
    ranges = np.linalg.norm(rays, axis=1)
    directions = rays / np.maximum(ranges, 1e-12)[:, None]
    forward = directions.mean(axis=0)
    if np.linalg.norm(forward) > 1e-6:
        forward /= np.linalg.norm(forward)
    if np.linalg.norm(forward) > 1e-6 and float((directions @ forward).min()) > np.cos(np.radians(80)):
        side = np.cross(forward, [0.0, 0.0, 1.0]) if abs(forward[2]) < 0.99 else np.cross(forward, [1.0, 0.0, 0.0])
        side /= np.linalg.norm(side)
        up = np.cross(forward, side)
        depth = directions @ forward
        view = np.column_stack([directions @ side / depth, directions @ up / depth])
    else:
        view = np.column_stack([np.arctan2(directions[:, 1], directions[:, 0]), np.arcsin(np.clip(directions[:, 2], -1, 1))])
    try:
        triangles = Delaunay(view).simplices
    except QhullError:                                   # fewer than 3 rays, or all in a line
        return np.zeros((0, 3), np.int64)
    corners = points[triangles]
    longest = np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2), axis=1)
    return triangles[longest <= max_edge_m]


def _scanned_surface_heights(local: np.ndarray, viewpoints: np.ndarray, lo: np.ndarray, shape: tuple[int, int],
                             cell_m: float, *, settings: SurfaceSettings = SurfaceSettings(),
                             samples: int = SURFACE_SAMPLES_PER_CELL, carving_passes: int = 4) -> np.ndarray:
    """(rows, cols) mean height over each cell of the surface the scanners saw (-inf where
    none did); points and viewpoints in the base plane's frame (pile_volume's "surface")."""
    import open3d as o3d

    max_edge_m, free_space_margin_m, layer_gap_m = settings.max_edge_m, settings.free_space_margin_m, settings.layer_gap_m
    scanners, owner = np.unique(viewpoints, axis=0, return_inverse=True)
    owner = owner.ravel()
    order = np.argsort(owner, kind="stable")
    vertices, vertex_owner = local[order], owner[order]
    starts = np.searchsorted(vertex_owner, np.arange(len(scanners) + 1))
    faces = [starts[k] + _view_triangles(vertices[starts[k]:starts[k + 1]], scanners[k], max_edge_m)
             for k in range(len(scanners)) if starts[k + 1] - starts[k] >= 3]
    faces = np.concatenate(faces) if faces else np.zeros((0, 3), np.int64)
    vertices32 = o3d.core.Tensor(vertices.astype(np.float32))
    # every return's ray, from its scanner to just short of the point: what it passes through is free
    offsets = vertices - scanners[vertex_owner]
    ranges = np.linalg.norm(offsets, axis=1)
    rays = o3d.core.Tensor(np.column_stack([scanners[vertex_owner], offsets / ranges[:, None]]).astype(np.float32))
    face_owner = vertex_owner[faces[:, 0]]
    alive = np.ones(len(faces), bool)
    for _ in range(carving_passes):                      # a ray's first hit only: drop it, look again
        kept = np.flatnonzero(alive)
        if not len(kept):
            break
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(vertices32, o3d.core.Tensor(faces[kept].astype(np.uint32)))
        hits = scene.cast_rays(rays)
        distance, primitive = hits["t_hit"].numpy(), hits["primitive_ids"].numpy()
        early = np.flatnonzero(np.isfinite(distance) & (distance < ranges - free_space_margin_m))
        seen_through = kept[primitive[early]]
        seen_through = seen_through[face_owner[seen_through] != vertex_owner[early]]
        if not len(seen_through):
            break
        alive[seen_through] = False
    faces, face_owner = faces[alive], face_owner[alive]
    scenes = []
    for scanner in np.unique(face_owner):                # each scanner's own surface
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(vertices32, o3d.core.Tensor(faces[face_owner == scanner].astype(np.uint32)))
        scenes.append(scene)
    heights = np.full(shape, -np.inf)
    if not scenes:
        return heights
    step = cell_m / samples
    above = float(vertices[:, 2].max()) + 1.0
    ys = lo[1] + (np.arange(shape[1] * samples) + 0.5) * step
    # a block of grid rows at a time: a survey's grid is millions of samples per scanner
    rows_per_block = max(1, SURFACE_SAMPLES_PER_BLOCK // (samples * samples * shape[1]))
    for first in range(0, shape[0], rows_per_block):
        rows = min(rows_per_block, shape[0] - first)
        xs = lo[0] + (first * samples + np.arange(rows * samples) + 0.5) * step
        grid_x, grid_y = np.meshgrid(xs, ys, indexing="ij")
        down = o3d.core.Tensor(np.column_stack([grid_x.ravel(), grid_y.ravel(), np.full(grid_x.size, above),
                                                np.zeros((grid_x.size, 2)), -np.ones(grid_x.size)]).astype(np.float32))
        # every scanner's surface under every sample, highest first (-inf where one saw nothing)
        layers = np.sort(np.stack([above - scene.cast_rays(down)["t_hit"].numpy() for scene in scenes]), axis=0)[::-1]
        seen = np.isfinite(layers)
        with np.errstate(invalid="ignore"):              # -inf below -inf: not joined
            joined = np.cumprod(np.diff(-layers, axis=0) < layer_gap_m, axis=0).astype(bool) & seen[1:]
        top_surface = np.vstack([seen[:1], joined]) & seen[:1]
        counts = top_surface.sum(axis=0)
        sample_heights = np.where(counts > 0, np.where(top_surface, layers, 0.0).sum(axis=0) / np.maximum(counts, 1),
                                  np.nan)
        per_cell = sample_heights.reshape(rows, samples, shape[1], samples)
        hit = np.isfinite(per_cell).sum(axis=(1, 3))
        heights[first:first + rows] = np.where(hit > 0, np.nansum(per_cell, axis=(1, 3)) / np.maximum(hit, 1), -np.inf)
    return heights


def _edge_ring(xyz: np.ndarray, tiles: int = 16, lowest_fraction: float = 0.05) -> np.ndarray:
    """The lowest points of the cloud's outer ring (the outermost tenth of its extent), per
    tile around it: where the ground shows under a pile that fills the scan."""
    centre = np.median(xyz[:, :2], axis=0)
    offset = xyz[:, :2] - centre
    radius = np.linalg.norm(offset, axis=1)
    ring = radius >= np.percentile(radius, 90)
    angle = np.floor((np.arctan2(offset[:, 1], offset[:, 0]) + np.pi) / (2 * np.pi) * tiles).astype(int) % tiles
    chosen = []
    for tile in range(tiles):
        points = xyz[ring & (angle == tile)]
        if len(points):
            keep = points[:, 2] <= np.percentile(points[:, 2], 100 * lowest_fraction)
            chosen.append(points[keep])
    return np.concatenate(chosen) if chosen else xyz[ring]


def _near_outline(xyz: np.ndarray, polygon: np.ndarray, distance_m: float) -> np.ndarray:
    """Points within `distance_m` (horizontally) of the polygon's edges."""
    near = np.zeros(len(xyz), bool)
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0)):
        edge = b - a
        t = np.clip(((xyz[:, :2] - a) @ edge) / max(edge @ edge, 1e-12), 0, 1)
        near |= np.linalg.norm(xyz[:, :2] - (a + t[:, None] * edge), axis=1) <= distance_m
    return xyz[near]
