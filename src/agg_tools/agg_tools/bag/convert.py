"""Bags people already have, brought to the MCAP bags this project plays: `agg bag convert`.

ROS 1 bags (`.bag`, common in field archives) and rosbag2 sqlite3 bags (`.db3` folders, the
default storage before Iron) are converted by rosbags' converter, which reads both, turns
ROS 1 messages into their ROS 2 counterparts (std_msgs, sensor_msgs, geometry_msgs, ...) and
writes a rosbag2 MCAP bag with the message definitions as schemas. Messages are copied, not
re-encoded by us; topics and types the converter cannot map are its error, named.
"""

from __future__ import annotations

from pathlib import Path

from agg_core.errors import BagError

__all__ = ["convert_bag"]


def convert_bag(sources: list[Path], out: Path) -> Path:
    """Convert `sources` (one or more ROS 1 .bag files, or one rosbag2 sqlite3 bag folder or
    .db3 file) into a rosbag2 MCAP bag folder `out` (which must not exist)."""
    from rosbags.convert import ConverterError, convert
    from rosbags.typesys import Stores, get_typestore

    sources = [Path(s) for s in sources]
    missing = [str(s) for s in sources if not s.exists()]
    if missing:
        raise BagError(f"no such bag: {', '.join(missing)}")
    if out.exists():
        raise BagError(f"{out}: output exists; choose another name or remove it")
    # a sqlite3 bag is named by its folder; rosbags takes the folder
    sources = [s.parent if s.suffix == ".db3" and (s.parent / "metadata.yaml").is_file() else s for s in sources]
    try:
        # ROS 1 bags carry their definitions; the Noetic store covers those that do not
        convert(srcs=sources, dst=out, dst_storage="mcap", dst_version=9, compress=None, compress_mode="file",
                default_typestore=get_typestore(Stores.ROS1_NOETIC), typestore=get_typestore(Stores.ROS2_JAZZY),
                exclude_topics=(), include_topics=(), exclude_msgtypes=(), include_msgtypes=())
    except ConverterError as error:
        raise BagError(f"{', '.join(map(str, sources))}: cannot convert: {error}") from None
    if not out.exists():
        raise BagError(f"{', '.join(map(str, sources))}: nothing to convert (no topics)")
    return out
