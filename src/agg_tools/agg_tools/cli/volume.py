"""`agg volume BAG_OR_CLOUD_FILE`: a stockpile's bulk volume above its base and its tonnage,
from a LiDAR or UAV results bag (its map-frame or reconstructed cloud) or a cloud file (PLY,
PCD, LAS, LAZ, E57), with a picture of the height map (agg_core.volume).

    agg volume out/uav_stockpile/results --gs 2.65 --porosity 0.4 --png out/pile_height.png
    agg volume survey.laz --base polygon --polygon 0,0 30,0 30,20 0,20 --bulk-density 1600 --units us
    agg volume scan.ply --polygon=-1.2,-1.2,1.2,-1.2,1.2,1.2,-1.2,1.2      # ground plane, inside the area
    agg volume bags/rig --cell-height surface    # a rig's scanner clouds and poses: merged, each scanner's surface
    agg volume station_1.pcd station_2.pcd station_3.pcd --cell-height surface   # a TLS survey's stations
    agg volume survey.e57 --cell-height surface  # a TLS export: every scan, each scanner where its pose says
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from agg_core.errors import ExitCode, UsageError
from agg_core.volume import CELL_HEIGHTS, SurfaceSettings

HELP = "bulk volume and tonnage of a stockpile cloud above its base"

#: the clouds of the graphs' results, in the order they are looked for
CLOUD_TOPICS = ("/recon/cloud", "/lidar/map/points", "/lidar/merged/points")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", type=Path, nargs="+",
                        help="a results bag, or cloud files (.ply, .pcd, .las, .laz, .e57) in one frame, e.g. a survey's "
                             "stations, measured as one cloud")
    parser.add_argument("--topic", help=f"the bag's PointCloud2 topic (default: the first of {', '.join(CLOUD_TOPICS)})")
    parser.add_argument("--frame", default="map",
                        help="a rig's bag of scanner clouds (no graph cloud in it): the frame their last clouds are "
                             "merged into with the bag's /tf_static and /tf (default map)")
    parser.add_argument("--base", choices=("plane", "lowest", "polygon"), default="plane",
                        help="base surface: plane (the ground around the pile, RANSAC; default), lowest (a plane "
                             "through the lowest points of the cloud's edge), polygon (through the points on --polygon)")
    parser.add_argument("--polygon", nargs="+", metavar="X,Y",
                        help="the surveyed area's vertices (m, cloud frame): the volume counted inside it; with "
                             "--base polygon also the base's edge (required there); with a negative coordinate "
                             "in one argument: --polygon=X,Y,X,Y,...")
    parser.add_argument("--cell", type=float, default=0.01, metavar="M", help="grid cell edge in m (default 0.01)")
    parser.add_argument("--cell-height", choices=CELL_HEIGHTS, default="mean",
                        help="a cell's height: the mean of its points (default), their median, the highest, or "
                             "surface: of each scanner's surface (a merged LiDAR cloud with its points' scanner "
                             "origins: vp_x, vp_y, vp_z as the LiDAR graph's /lidar/map/points, a PCD's VIEWPOINT, "
                             "an E57 scan's pose, or --scanner-origin)")
    defaults = SurfaceSettings()
    parser.add_argument("--surface-max-edge", type=float, default=defaults.max_edge_m, metavar="M",
                        help="--cell-height surface: a scanner's triangles with a longer edge span a jump in range "
                             f"and are dropped (default {defaults.max_edge_m:g}; longer for a scanner whose rays "
                             "land further apart)")
    parser.add_argument("--surface-margin", type=float, default=defaults.free_space_margin_m, metavar="M",
                        help="... a triangle another scanner's ray passes through more than this short of its "
                             f"return is dropped (default {defaults.free_space_margin_m:g})")
    parser.add_argument("--surface-layer-gap", type=float, default=defaults.layer_gap_m, metavar="M",
                        help="... the scanners' surfaces within this of the highest are averaged (default "
                             f"{defaults.layer_gap_m:g}; longer for noisier ranges)")
    parser.add_argument("--scanner-origin", action="append", metavar="X,Y,Z",
                        help="cloud files: where the scanner of each stood (m, the files' frame), once per file in "
                             "their order, for --cell-height surface where the files do not say (with a negative "
                             "coordinate: --scanner-origin=X,Y,Z)")
    parser.add_argument("--bulk-density", type=float, metavar="KG_M3", help="the pile's bulk density (kg/m^3)")
    parser.add_argument("--gs", type=float, help="or the rock's specific gravity ...")
    parser.add_argument("--porosity", type=float, help="... and the pile's porosity (0 to 1)")
    parser.add_argument("--units", choices=("si", "us"), default="si", help="si (m^3, t) or us (yd^3, US tons)")
    parser.add_argument("--png", type=Path, help="write a picture of the height map")


def read_cloud(source: Path, topic: str | None, *, with_viewpoints: bool = False, frame: str = "map",
               need_viewpoints: bool = False):
    """(N, 3) points and where they came from: a cloud file, or a bag's last cloud on `topic`
    (default: the first graph cloud of CLOUD_TOPICS), or, in a rig's bag of scanner clouds
    with their poses on /tf(_static), every scanner's last cloud merged into `frame` (when it
    has no graph cloud, or `need_viewpoints` and its graph cloud has none);
    `with_viewpoints`: (points, each point's scanner origin or None, where they came from)."""
    import numpy as np
    from agg_core.cloudio import CLOUD_SUFFIXES

    if source.is_file() and source.suffix.lower() in CLOUD_SUFFIXES:
        xyz, viewpoints, origin = read_cloud_files([source])
        return (xyz, viewpoints, origin) if with_viewpoints else (xyz, origin)
    if not source.exists():
        raise UsageError(f"{source}: no such bag or cloud file")
    from agg_ros.convert import pointcloud2_to_xyz_viewpoints

    from agg_tools.bag import BagReader
    from agg_tools.ros.types import decoded_messages

    topics = BagReader(source).topics
    clouds = [name for name, info in topics.items() if info.type == "sensor_msgs/msg/PointCloud2"]
    chosen = topic or next((t for t in CLOUD_TOPICS if t in clouds), None)
    scanners = sorted(c for c in clouds if c not in CLOUD_TOPICS)
    can_merge = topic is None and scanners and any(t in topics for t in ("/tf_static", "/tf"))
    if can_merge and (chosen is None or (need_viewpoints and not _has_viewpoints(source, chosen))):
        xyz, viewpoints, origin = _merged_scanner_clouds(source, scanners, frame)
        return (xyz, viewpoints, origin) if with_viewpoints else (xyz, origin)
    if chosen is None or chosen not in clouds:
        raise UsageError(f"{source}: no cloud {'on ' + topic if topic else 'of the graphs'}; its PointCloud2 topics: "
                         f"{', '.join(sorted(clouds)) or 'none'} (choose one with --topic)")
    last = None
    for _, _, message in decoded_messages(source, [chosen]):
        last = message
    xyz, viewpoints = pointcloud2_to_xyz_viewpoints(last)
    origin = f"{source} {chosen} (frame {last.header.frame_id})"
    xyz = xyz.astype(np.float64)
    return (xyz, viewpoints, origin) if with_viewpoints else (xyz, origin)


def read_cloud_files(paths: list[Path], scanner_origins: list[np.ndarray] | None = None):
    """Cloud files in one frame as one cloud: (points, each point's scanner origin or None,
    where they came from). A file's origins are its own (agg_core.cloudio) unless
    `scanner_origins` gives one per file; None unless every file has them."""
    from agg_core.cloudio import CLOUD_SUFFIXES, read_cloud_file

    for path in paths:
        if not path.is_file() or path.suffix.lower() not in CLOUD_SUFFIXES:
            raise UsageError(f"{path}: not a cloud file ({', '.join(CLOUD_SUFFIXES)}); a bag is measured alone")
    if scanner_origins is not None and len(scanner_origins) != len(paths):
        raise UsageError(f"--scanner-origin given {len(scanner_origins)} times for {len(paths)} cloud files: once per file")
    files = [read_cloud_file(path) for path in paths]
    if scanner_origins is not None:
        viewpoints = [np.broadcast_to(origin, f.xyz.shape) for origin, f in zip(scanner_origins, files)]
        stated = " (scanner origins: --scanner-origin)"
    elif all(f.viewpoints is not None for f in files):
        viewpoints = [f.viewpoints for f in files]
        stated = f" (scanner origins: {'; '.join(f'{f.path.name}: {f.viewpoint_source}' for f in files)})"
    else:
        viewpoints = None
        missing = [f.path.name for f in files if f.viewpoints is None]
        stated = f" (no scanner origin in {', '.join(missing)})" if len(files) > 1 else ""
    xyz = np.concatenate([f.xyz for f in files])
    named = str(paths[0]) if len(paths) == 1 else f"{len(paths)} cloud files ({', '.join(p.name for p in paths)})"
    return xyz, None if viewpoints is None else np.concatenate(viewpoints), named + stated


def _has_viewpoints(source: Path, topic: str) -> bool:
    from agg_core.cloudprep import VIEWPOINT_FIELDS

    from agg_tools.ros.types import decoded_messages

    for _, _, message in decoded_messages(source, [topic]):
        return all(name in {f.name for f in message.fields} for name in VIEWPOINT_FIELDS)
    return False


def _merged_scanner_clouds(source: Path, topics: list[str], frame: str):
    """Each scanner topic's last cloud moved into `frame` by the bag's transforms and merged
    as cloud_merge merges them, with every point's scanner origin (agg_core.cloudprep)."""
    from agg_core.cloudprep import VIEWPOINT_FIELDS, merge_point_sets
    from agg_core.frames import TransformError, TransformTree
    from agg_ros.convert import ConversionError, pointcloud2_to_structured, stamp_to_ns
    from agg_ros.tf import message_to_transforms

    from agg_tools.ros.types import decoded_messages

    tree = TransformTree(cache_s=1e9)                    # the whole bag's transforms
    last = {}
    for name, _, message in decoded_messages(source, ["/tf_static", "/tf", *topics]):
        if name in ("/tf_static", "/tf"):
            for transform in message_to_transforms(message):
                tree.set_transform(transform, static=name == "/tf_static")
        else:
            last[name] = message
    sets, matrices = [], []
    for name in topics:
        message = last[name]
        try:
            matrices.append(tree.lookup(frame, message.header.frame_id, stamp_to_ns(message.header.stamp)))
            sets.append(pointcloud2_to_structured(message))
        except (TransformError, ConversionError) as error:
            raise UsageError(f"{source} {name}: {error} (choose the frame with --frame, or a cloud with --topic)") from None
    try:
        merged = merge_point_sets(sets, matrices, viewpoints=True)
    except ValueError as error:
        raise UsageError(f"{source}: scanner clouds {', '.join(topics)} not merged: {error}") from None
    xyz = np.stack([merged[a] for a in "xyz"], axis=1).astype(np.float64)
    viewpoints = np.stack([merged[n] for n in VIEWPOINT_FIELDS], axis=1)
    finite = np.isfinite(xyz).all(axis=1)
    return xyz[finite], viewpoints[finite], f"{source}: {len(topics)} scanner clouds merged (frame {frame})"


def run(args: argparse.Namespace) -> int:
    from agg_core.volume import bulk_density, describe_volume, pile_volume

    density = None
    if args.bulk_density is not None or args.gs is not None or args.porosity is not None:
        try:
            density = bulk_density(bulk_density_kg_m3=args.bulk_density, specific_gravity=args.gs, porosity=args.porosity)
        except ValueError as error:
            raise UsageError(str(error)) from None
    polygon = None
    if args.base == "polygon" and not args.polygon:
        raise UsageError("--base polygon needs --polygon X,Y X,Y X,Y ...")
    if args.polygon:
        # vertices X,Y X,Y ... or, where a coordinate is negative (argparse takes "-1.2,..." for
        # an option), one argument --polygon=X,Y,X,Y,...
        try:
            numbers = [float(v) for item in args.polygon for v in item.split(",")]
        except ValueError:
            numbers = []
        if len(numbers) < 6 or len(numbers) % 2:
            raise UsageError(f"--polygon {' '.join(args.polygon)}: write each vertex as X,Y in m, three or more "
                             "(with a negative coordinate: --polygon=X,Y,X,Y,...)")
        polygon = [tuple(numbers[i:i + 2]) for i in range(0, len(numbers), 2)]
    try:
        surface = SurfaceSettings(max_edge_m=args.surface_max_edge, free_space_margin_m=args.surface_margin,
                                  layer_gap_m=args.surface_layer_gap)
    except ValueError as error:
        raise UsageError(str(error)) from None
    scanner_origins = None
    if args.scanner_origin:
        scanner_origins = []
        for text in args.scanner_origin:
            try:
                scanner_origins.append(np.array([float(v) for v in text.split(",")]))
            except ValueError:
                scanner_origins.append(np.zeros(0))
            if scanner_origins[-1].shape != (3,) or not np.isfinite(scanner_origins[-1]).all():
                raise UsageError(f"--scanner-origin {text}: write X,Y,Z in m (with a negative coordinate: "
                                 "--scanner-origin=X,Y,Z)")
    if len(args.source) > 1 or scanner_origins is not None:
        xyz, viewpoints, origin = read_cloud_files(args.source, scanner_origins)
    else:
        xyz, viewpoints, origin = read_cloud(args.source[0], args.topic, with_viewpoints=True, frame=args.frame,
                                             need_viewpoints=args.cell_height == "surface")
    if args.cell_height == "surface" and viewpoints is None:
        raise UsageError(f"{origin}: --cell-height surface needs each point's scanner origin (fields vp_x, vp_y, "
                         "vp_z, as cloud_merge publishes them on /lidar/map/points; a PCD's VIEWPOINT; or "
                         "--scanner-origin for each cloud file); this cloud has none: use median")
    try:
        result = pile_volume(xyz, base=args.base, cell_m=args.cell, polygon_xy=polygon, cell_height=args.cell_height,
                             viewpoints=viewpoints if args.cell_height == "surface" else None, surface=surface)
    except ValueError as error:
        raise UsageError(f"{origin}: {error}") from None
    print(f"{origin}: {result.points:,} points")
    print(describe_volume(result.volume_m3, result.footprint_m2, result.max_height_m, base=result.base,
                          cell_m=result.cell_m, bulk_density_kg_m3=density, units=args.units)
          + f" ({args.cell_height} height per cell, {result.filled_cells} empty cells filled)")
    if args.png:
        _height_map_png(result, args.png)
        print(f"wrote {args.png}")
    return ExitCode.OK


def _height_map_png(result, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6, 5), dpi=110)
    rows, cols = result.heights.shape
    x0, y0 = result.origin_xy
    image = axis.imshow(result.heights.T * 1000, origin="lower", cmap="viridis",
                        extent=(x0, x0 + rows * result.cell_m, y0, y0 + cols * result.cell_m))
    figure.colorbar(image, ax=axis, label="height above the base (mm)")
    axis.set_xlabel("x on the base (m)")
    axis.set_ylabel("y on the base (m)")
    axis.set_title(f"{result.volume_m3:.4g} m^3 above the {result.base} base", fontsize=10)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    plt.close(figure)
