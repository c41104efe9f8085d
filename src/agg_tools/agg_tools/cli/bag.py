"""Bags on disk: `agg bag info BAG` prints what `ros2 bag info` prints (and exits 3 on a
damaged bag, saying how to repair it); `agg bag reindex BAG` repairs a bag whose recorder was
killed (agg_tools.bag.repair); `agg bag convert` brings ROS 1 and sqlite3 bags to MCAP;
`agg bag from-images
DIR_OR_GLOB --out BAG` turns a folder of photos into a camera bag (Image + CameraInfo per
photo) that the stockpile-photo graph answers frame by frame:

    agg bag from-images photos/ --out bags/my_pile            # then set photo_player's bag
    agg bag from-images "site/*.JPG" --out bags/site --order exif-time --calibration phone.yaml
"""

from __future__ import annotations

import argparse
import datetime
from pathlib import Path

from agg_core.errors import ExitCode

from agg_tools.bag import BagReader

HELP = "describe a bag, or make one from photos"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_verb", metavar="info|reindex|convert|from-images", required=True)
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
    from agg_ros.convert import CameraIntrinsics, intrinsics_to_camera_info, make_header, numpy_to_image
    from rclpy.serialization import serialize_message

    from agg_tools.bag import BagWriter, message_definition
    from agg_tools.bag.qos import RELIABLE_VOLATILE
    from agg_tools.photo_bag import find_photos, order_photos, plan_frames, read_calibration_yaml, read_photo

    if args.out.exists():
        raise UsageError(f"{args.out}: output exists; choose another name or remove it")
    photos = order_photos(find_photos(args.photos), args.order)
    sizes = {path: read_photo(path).shape[:2] for path, _ in photos}
    calibration = read_calibration_yaml(args.calibration) if args.calibration else None
    frames = plan_frames(photos, start_ns=args.start_ns, period_s=args.period, calibration=calibration, sizes=sizes)
    base = "/" + args.camera.strip("/")
    frame_id = args.frame_id or f"{base.strip('/').replace('/', '_')}_optical"
    image_topic, info_topic = f"{base}/image_raw", f"{base}/camera_info"
    try:
        with BagWriter(args.out, compression="zstd") as writer:
            writer.add_topic(image_topic, "sensor_msgs/msg/Image", message_definition("sensor_msgs/msg/Image"),
                             [RELIABLE_VOLATILE])
            if any(frame.k is not None for frame in frames):
                writer.add_topic(info_topic, "sensor_msgs/msg/CameraInfo",
                                 message_definition("sensor_msgs/msg/CameraInfo"), [RELIABLE_VOLATILE])
            for frame in frames:
                rgb = read_photo(frame.path)
                header = make_header(frame_id, frame.stamp_ns)
                if frame.k is not None:             # the intrinsics first: the node reads them for this image
                    model = calibration["distortion_model"] if calibration else "plumb_bob"
                    intrinsics = CameraIntrinsics(rgb.shape[1], rgb.shape[0], frame.k, frame.distortion, model)
                    writer.write(info_topic, frame.stamp_ns, serialize_message(intrinsics_to_camera_info(intrinsics, header)))
                writer.write(image_topic, frame.stamp_ns, serialize_message(numpy_to_image(rgb, "rgb8", header)))
    except BaseException:
        shutil.rmtree(args.out, ignore_errors=True)
        raise
    sources: dict[str, int] = {}
    for frame in frames:
        sources[frame.intrinsics_source] = sources.get(frame.intrinsics_source, 0) + 1
    print(f"wrote {args.out}: {len(frames)} frames on {image_topic} ({frames[0].path.name} .. {frames[-1].path.name}, "
          f"ordered by {args.order})")
    print("  intrinsics: " + ", ".join(f"{count} from {source}" for source, count in sorted(sources.items()))
          + ("" if "none" not in sources else f" (no {info_topic} for those: the node scales by its ball alone)"))
    return ExitCode.OK
