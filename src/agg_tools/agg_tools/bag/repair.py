"""Repairing a bag whose recorder was killed: `agg bag reindex BAG`.

A recorder killed without warning (SIGKILL, power cut) leaves an MCAP file without its
summary section, which the mcap library's ordinary reader (`make_reader(...).iter_messages()`),
rosbags and Foxglove need. The messages themselves are intact up to the last complete chunk;
a record-by-record read (agg_tools.bag.BagReader falls back to one) recovers them. Reindexing
writes them, with their schemas, channels and QoS, into a new complete file with a summary
and a current metadata.yaml. The mcap library has no in-place "recover" for Python (its CLI,
in Go, has `mcap recover`, which is not installed here), hence this.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from agg_core.errors import BagError

from agg_tools.bag.reader import BagReader
from agg_tools.bag.writer import BagWriter

__all__ = ["ReindexResult", "reindex_bag"]

ORIGINAL_SUFFIX = ".orig"


@dataclass
class ReindexResult:
    path: Path                   # the reindexed MCAP file
    messages: int
    topics: int
    originals: list[Path]        # the files it replaces, kept beside it with ORIGINAL_SUFFIX
    damage: str                  # what the reading stopped at ('' when the bag read to its end)


def _compression_of(path: Path) -> str:
    """The chunk compression of an MCAP file, read from its first chunk ('none' if unknown)."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    try:
        with open(path, "rb") as stream:
            for record in StreamReader(stream, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    return record.compression if record.compression in ("zstd", "lz4") else "none"
    except Exception:  # noqa: BLE001 - a damaged file: its messages are read the robust way below
        pass
    return "none"


def reindex_bag(bag: str | Path) -> ReindexResult:
    """Rewrite every readable message of `bag` (a folder or one .mcap file) into one complete
    MCAP file; the original files are kept as <name>.orig. Raises BagError when nothing in the
    bag can be read."""
    reader = BagReader(bag)
    folder = reader.path if reader.path.is_dir() else reader.path.parent
    target_name = reader.files[0].name
    staging = folder.parent / f".{folder.name}.reindex"
    if staging.exists():
        shutil.rmtree(staging)
    writer = BagWriter(staging, file_name=target_name, compression=_compression_of(reader.files[0]))
    damage = ""
    count = 0
    try:
        for topic in reader.topics.values():
            writer.add_topic(topic.name, topic.type, topic.message_definition, topic.offered_qos_profiles,
                             topic.type_description_hash)
        try:
            for message in reader.messages():
                writer.write(message.topic, message.log_time_ns, message.data, message.publish_time_ns)
                count += 1
        except BagError as error:             # after the last readable message
            damage = str(error)
        writer.close()
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    originals = []
    for path in reader.files:
        kept = path.with_name(path.name + ORIGINAL_SUFFIX)
        path.replace(kept)
        originals.append(kept)
    (staging / target_name).replace(folder / target_name)
    if reader.path.is_dir():
        (staging / "metadata.yaml").replace(folder / "metadata.yaml")
    shutil.rmtree(staging, ignore_errors=True)
    return ReindexResult(folder / target_name, count, len(reader.topics), originals, damage)
