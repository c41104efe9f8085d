"""Bags on disk: `agg bag info BAG` prints what `ros2 bag info` prints (and exits 3 on a
damaged bag, saying how to repair it); `agg bag reindex BAG` repairs a bag whose recorder was
killed (agg_tools.bag.repair); `agg bag convert` brings ROS 1 and sqlite3 bags to MCAP;
`agg bag from-images
DIR_OR_GLOB --out BAG` turns a folder of photos into a camera bag (Image + CameraInfo per
photo) that the stockpile-photo graph answers frame by frame, or with --compressed a UAV bag
(CompressedImage + CameraInfo, and NavSatFix from EXIF GPS) for the UAV graphs; `agg bag
from-clouds` turns PLY / PCD / LAS / LAZ / E57 files into a LiDAR bag (agg_tools.cloud_bag):

    agg bag from-images photos/ --out bags/my_pile            # then set photo_player's bag
    agg bag from-images "site/*.JPG" --out bags/site --order exif-time --calibration phone.yaml
    agg bag from-images flight/ --out bags/flight --compressed --camera /uav/camera --order exif-time
    agg bag from-clouds scans/*.laz --out bags/survey
    agg bag from-clouds rig/ --per-scanner --poses rig_poses.yaml --out bags/rig
"""

from __future__ import annotations

import argparse
import datetime
from pathlib import Path

from agg_core.errors import ExitCode

from agg_tools.bag import BagReader

HELP = "describe, repair or convert a bag, or make one from photos or point cloud files"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_verb", metavar="info|reindex|convert|from-images|from-clouds", required=True)
    info = sub.add_parser("info", help="files, duration, topics, counts (exit 3 when damaged)")
    info.add_argument("bag")
    reindex = sub.add_parser("reindex", help="repair a bag whose recorder was killed: every readable message "
                             "into a complete file with a summary (the original kept as *.orig)")
    reindex.add_argument("bag")
    convert = sub.add_parser("convert", help="a ROS 1 bag (.bag) or a rosbag2 sqlite3 bag (.db3) to a rosbag2 MCAP "
                             "bag that agg play and the graphs read (rosbags' converter)")
    convert.add_argument("sources", nargs="+", type=Path, metavar="BAG",
                         help="ROS 1 .bag file(s), or a sqlite3 bag folder or .db3 file")
    convert.add_argument("--out", required=True, type=Path, help="MCAP bag folder to write (must not exist)")
    photos = sub.add_parser("from-images", help="a camera bag from photos (JPEG, PNG, TIFF): one frame per file")
    photos.add_argument("photos", metavar="DIR_OR_GLOB", help="a folder of photos, or a glob (quote it)")
    photos.add_argument("--out", required=True, type=Path, help="bag folder to write (must not exist)")
    photos.add_argument("--camera", default="/camera", help="topic base: <camera>/image_raw and <camera>/camera_info "
                        "(default /camera, what graphs/stockpile_2d.yaml's node reads)")
    photos.add_argument("--frame-id", help="the images' frame (default: <camera>_optical without the slash)")
    photos.add_argument("--order", choices=("name", "exif-time"), default="name",
                        help="frame order: file name (numbers as numbers; default) or EXIF time taken")
    photos.add_argument("--period", type=float, default=1.0, metavar="S",
                        help="seconds between frames ordered by name (default 1)")
    photos.add_argument("--calibration", type=Path, metavar="YAML",
                        help="camera_info calibration (ROS YAML) for every photo, over their EXIF")
    photos.add_argument("--start-ns", type=int, default=1_700_000_000_000_000_000,
                        help="stamp of the first frame (default: the bundled bags' start)")
    photos.add_argument("--compressed", action="store_true",
                        help="write <camera>/image_raw/compressed (the files' own JPEG or PNG bytes, as a UAV "
                             "streams them; what graphs/uav_stockpile.yaml reads) instead of <camera>/image_raw")
    photos.add_argument("--gps-topic", default=None, metavar="TOPIC",
                        help="where photos carry EXIF GPS, a sensor_msgs/NavSatFix per photo, stamped like it "
                             "(default: gps/fix beside the camera's namespace, e.g. /uav/gps/fix)")
    clouds = sub.add_parser("from-clouds", help="a LiDAR bag from point cloud files (PLY, PCD, LAS, LAZ, E57)")
    clouds.add_argument("clouds", nargs="+", metavar="FILE_DIR_OR_GLOB", help="cloud files, folders of them, or globs")
    clouds.add_argument("--out", required=True, type=Path, help="bag folder to write (must not exist)")
    clouds.add_argument("--topic", default="/lidar/points",
                        help="the clouds' topic (default /lidar/points); with --per-scanner the prefix of "
                             "<prefix>/<scanner>/points (default then /lidar)")
    clouds.add_argument("--frame", default="map", help="the clouds' frame, or with --poses the scanners' parent "
                        "(default map)")
    clouds.add_argument("--per-scanner", action="store_true",
                        help="each file is one scanner's cloud of one scan: its own topic and, with --poses, its own "
                             "frame (named after the file)")
    clouds.add_argument("--poses", type=Path, metavar="YAML",
                        help="with --per-scanner: each scanner's pose in --frame (scanners: {NAME: {translation: "
                             "[x, y, z], rotation: [qx, qy, qz, qw]}}), written as /tf_static")
    clouds.add_argument("--georef-frame", default="utm",
                        help="far-off coordinates are shifted near zero; the shift is a static transform from this "
                             "frame to --frame (default utm)")
    clouds.add_argument("--period", type=float, default=1.0, metavar="S", help="seconds between clouds (default 1)")
    clouds.add_argument("--start-ns", type=int, default=1_700_000_000_000_000_000,
                        help="stamp of the first cloud (default: the bundled bags' start)")


def _size(num_bytes: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if num_bytes < 1024 or unit == "GiB":
            return f"{num_bytes:.1f} {unit}" if unit != "B" else f"{num_bytes} B"
        num_bytes /= 1024
    return f"{num_bytes}"


def _time(ns: int) -> str:
    moment = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.UTC)
    return f"{moment.strftime('%b %d %Y %H:%M:%S.%f')[:-3]} UTC ({ns // 1_000_000_000}.{ns % 1_000_000_000:09d})"


def run(args: argparse.Namespace) -> int:
    if args.bag_verb == "from-images":
        return _from_images(args)
    if args.bag_verb == "from-clouds":
        return _from_clouds(args)
    if args.bag_verb == "reindex":
        return _reindex(args)
    if args.bag_verb == "convert":
        from agg_tools.bag.convert import convert_bag

        out = convert_bag(args.sources, args.out)
        reader = BagReader(out)
        print(f"converted into {out}: {reader.message_count} messages on {len(reader.topics)} topics")
        return ExitCode.OK
    reader = BagReader(args.bag)
    start, end = reader.time_bounds_ns()
    width = 19
    print(f"{'Files:':<{width}}{reader.files[0].name}")
    for path in reader.files[1:]:
        print(f"{'':<{width}}{path.name}")
    print(f"{'Bag size:':<{width}}{_size(sum(p.stat().st_size for p in reader.files))}")
    print(f"{'Storage id:':<{width}}mcap")
    print(f"{'Duration:':<{width}}{(end - start) / 1e9:.9f}s")
    print(f"{'Start:':<{width}}{_time(start)}")
    print(f"{'End:':<{width}}{_time(end)}")
    print(f"{'Messages:':<{width}}{reader.message_count}")
    topics = sorted(reader.topics.values(), key=lambda t: t.name)
    for index, topic in enumerate(topics):
        label = "Topic information:" if index == 0 else ""
        print(f"{label:<{width}}Topic: {topic.name} | Type: {topic.type} | Count: {topic.message_count} | "
              f"Serialization Format: {topic.serialization_format}")
    if not topics:
        print(f"{'Topic information:':<{width}}(none)")
    damaged = reader.damaged_files
    for path, reason in damaged.items():
        print(f"{'Damaged:':<{width}}{path.name}: {reason}")
    if damaged:
        print(f"{'Repair:':<{width}}agg bag reindex {args.bag}   (a killed recording: every readable message into a "
              "complete file; the original kept as *.orig)")
        return ExitCode.BAD_BAG
    return ExitCode.OK


def _reindex(args: argparse.Namespace) -> int:
    from agg_tools.bag.repair import reindex_bag

    result = reindex_bag(args.bag)
    stopped = f"; reading stopped at: {result.damage}" if result.damage else ""
    print(f"reindexed {result.messages} messages on {result.topics} topics into {result.path}{stopped}")
    print(f"the original file(s) kept as {', '.join(p.name for p in result.originals)}: delete them once checked")
    return ExitCode.OK


def _from_images(args: argparse.Namespace) -> int:
    """Every photo decoded and planned first (a bad one is an error before anything is
    written); a bag left half-written by a failure is removed."""
    import shutil

    from agg_core.errors import UsageError
    from agg_ros.convert import CameraIntrinsics, intrinsics_to_camera_info, make_header, navsat_fix, numpy_to_image
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import CompressedImage

    from agg_tools.bag import BagWriter, message_definition
    from agg_tools.bag.qos import RELIABLE_VOLATILE
    from agg_tools.photo_bag import (
        compressed_photo,
        exif_gps,
        find_photos,
        order_photos,
        plan_frames,
        read_calibration_yaml,
        read_photo,
    )

    if args.out.exists():
        raise UsageError(f"{args.out}: output exists; choose another name or remove it")
    photos = order_photos(find_photos(args.photos), args.order)
    sizes = {path: read_photo(path).shape[:2] for path, _ in photos}
    calibration = read_calibration_yaml(args.calibration) if args.calibration else None
    frames = plan_frames(photos, start_ns=args.start_ns, period_s=args.period, calibration=calibration, sizes=sizes)
    base = "/" + args.camera.strip("/")
    frame_id = args.frame_id or f"{base.strip('/').replace('/', '_')}_optical"
    image_topic, info_topic = f"{base}/image_raw", f"{base}/camera_info"
    image_type = "sensor_msgs/msg/Image"
    if args.compressed:
        image_topic, image_type = f"{base}/image_raw/compressed", "sensor_msgs/msg/CompressedImage"
    fixes = {frame.path: exif_gps(frame.path) for frame in frames}
    gps_topic = args.gps_topic or (base.rsplit("/", 1)[0] or "") + "/gps/fix"
    try:
        with BagWriter(args.out, compression="zstd") as writer:
            writer.add_topic(image_topic, image_type, message_definition(image_type), [RELIABLE_VOLATILE])
            if any(frame.k is not None for frame in frames):
                writer.add_topic(info_topic, "sensor_msgs/msg/CameraInfo",
                                 message_definition("sensor_msgs/msg/CameraInfo"), [RELIABLE_VOLATILE])
            if any(fix is not None for fix in fixes.values()):
                writer.add_topic(gps_topic, "sensor_msgs/msg/NavSatFix", message_definition("sensor_msgs/msg/NavSatFix"),
                                 [RELIABLE_VOLATILE])
            for frame in frames:
                rgb = read_photo(frame.path)
                header = make_header(frame_id, frame.stamp_ns)
                if frame.k is not None:             # the intrinsics first: the node reads them for this image
                    model = calibration["distortion_model"] if calibration else "plumb_bob"
                    intrinsics = CameraIntrinsics(rgb.shape[1], rgb.shape[0], frame.k, frame.distortion, model)
                    writer.write(info_topic, frame.stamp_ns, serialize_message(intrinsics_to_camera_info(intrinsics, header)))
                if fixes[frame.path] is not None:
                    writer.write(gps_topic, frame.stamp_ns, serialize_message(
                        navsat_fix(*fixes[frame.path], make_header("gps", frame.stamp_ns))))
                if args.compressed:
                    data, kind = compressed_photo(frame.path, rgb)
                    message = CompressedImage(header=header, format=kind, data=data)
                else:
                    message = numpy_to_image(rgb, "rgb8", header)
                writer.write(image_topic, frame.stamp_ns, serialize_message(message))
    except BaseException:
        shutil.rmtree(args.out, ignore_errors=True)
        raise
    sources: dict[str, int] = {}
    for frame in frames:
        sources[frame.intrinsics_source] = sources.get(frame.intrinsics_source, 0) + 1
    print(f"wrote {args.out}: {len(frames)} frames on {image_topic} ({frames[0].path.name} .. {frames[-1].path.name}, "
          f"ordered by {args.order})")
    located = sum(fix is not None for fix in fixes.values())
    if located:
        print(f"  GPS: {located} of {len(frames)} photos located, NavSatFix on {gps_topic}")
    print("  intrinsics: " + ", ".join(f"{count} from {source}" for source, count in sorted(sources.items()))
          + ("" if "none" not in sources else f" (no {info_topic} for those: the node scales by its ball alone)"))
    return ExitCode.OK


def _from_clouds(args: argparse.Namespace) -> int:
    """Every file read and planned first (a bad one is an error before anything is written); a
    bag left half-written by a failure is removed."""
    import shutil

    import numpy as np
    from agg_core.cloudprep import VIEWPOINT_FIELDS
    from agg_core.errors import UsageError
    from agg_core.frames import transform_points
    from agg_ros.convert import make_header, pack_rgb, xyz_to_pointcloud2
    from agg_ros.tf import static_transforms_message, transform_stamped
    from rclpy.serialization import serialize_message

    from agg_tools.bag import BagWriter, message_definition
    from agg_tools.bag.qos import RELIABLE_VOLATILE, STATIC_TRANSFORMS
    from agg_tools.cloud_bag import find_clouds, plan_clouds, read_poses_yaml

    if args.out.exists():
        raise UsageError(f"{args.out}: output exists; choose another name or remove it")
    if args.poses and not args.per_scanner:
        raise UsageError("--poses gives scanner poses: use it with --per-scanner")
    topic = args.topic if not (args.per_scanner and args.topic == "/lidar/points") else "/lidar"
    poses = read_poses_yaml(args.poses) if args.poses else None
    plans, origin = plan_clouds(find_clouds(args.clouds), per_scanner=args.per_scanner, topic=topic, frame=args.frame,
                                start_ns=args.start_ns, period_s=args.period, poses=poses)
    transforms = []
    if poses is not None:
        transforms += [transform_stamped(args.frame, plan.frame, poses[plan.frame], args.start_ns) for plan in plans]
    if origin.any():
        shift = np.eye(4)
        shift[:3, 3] = origin
        transforms.append(transform_stamped(args.georef_frame, args.frame, shift, args.start_ns))
    definition = message_definition("sensor_msgs/msg/PointCloud2")
    try:
        with BagWriter(args.out, compression="zstd") as writer:
            if transforms:
                writer.add_topic("/tf_static", "tf2_msgs/msg/TFMessage", message_definition("tf2_msgs/msg/TFMessage"),
                                 [STATIC_TRANSFORMS])
                writer.write("/tf_static", args.start_ns, serialize_message(static_transforms_message(transforms)))
            for plan in plans:
                writer.add_topic(plan.topic, "sensor_msgs/msg/PointCloud2", definition, [RELIABLE_VOLATILE])
            for plan in plans:
                shifted = np.eye(4)
                shifted[:3, 3] = -origin
                xyz = transform_points(shifted, plan.cloud.xyz).astype(np.float32)
                fields = dict(plan.cloud.fields)
                if all(name in fields for name in VIEWPOINT_FIELDS):    # scanner origins move with the points
                    fields.update({name: fields[name] - origin[axis] for axis, name in enumerate(VIEWPOINT_FIELDS)})
                if "rgb" in fields:
                    fields["rgb"] = pack_rgb(fields["rgb"])
                cloud = xyz_to_pointcloud2(xyz, make_header(plan.frame, plan.stamp_ns), **fields)
                writer.write(plan.topic, plan.stamp_ns, serialize_message(cloud))
    except BaseException:
        shutil.rmtree(args.out, ignore_errors=True)
        raise
    points = sum(len(plan.cloud.xyz) for plan in plans)
    print(f"wrote {args.out}: {len(plans)} clouds, {points:,} points on "
          f"{len({p.topic for p in plans})} topic(s) ({plans[0].topic}{' ..' if len(plans) > 1 else ''})")
    dropped = sum(plan.cloud.dropped_non_finite for plan in plans)
    if dropped:
        print(f"  {dropped} non-finite points left out")
    if origin.any():
        print(f"  coordinates shifted by -({origin[0]:.0f}, {origin[1]:.0f}, {origin[2]:.0f}) m into {args.frame!r}; "
              f"the shift is /tf_static {args.georef_frame} -> {args.frame}")
    if poses is not None:
        print(f"  {len(plans)} scanner poses on /tf_static ({args.frame} -> {', '.join(p.frame for p in plans)})")
    return ExitCode.OK
