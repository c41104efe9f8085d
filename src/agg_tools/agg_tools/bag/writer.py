"""Writing rosbag2-compatible MCAP bags (what `ros2 bag record -s mcap` writes).

Layout: <out>/<out-name>_0.mcap plus <out>/metadata.yaml (rosbag2 version 9). The MCAP file
uses the "ros2" profile, ros2msg schemas holding the full message definitions, CDR
messages, and channel metadata with the offered QoS profiles, so rosbags, the mcap tools
and Foxglove open it.

A recorder killed without warning loses only the chunk in progress: chunks close when they
reach `chunk_size` (1 MiB) or at each `checkpoint()` (the recorder calls it every second),
and each checkpoint also syncs the file to disk and rewrites metadata.yaml with what is
recorded so far, as rosbag2 keeps its metadata current. metadata.yaml exists from the start.
A killed file has no summary; `agg bag reindex` writes one.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import yaml
from agg_core.errors import BagError
from mcap.writer import CompressionType, Writer

from agg_tools.bag.qos import QosDict, dump_qos_profiles

__all__ = ["DEFAULT_CHUNK_SIZE", "BagWriter"]

DEFAULT_CHUNK_SIZE = 1024 * 1024

_COMPRESSION = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}


@dataclass
class _Topic:
    name: str
    type: str
    definition: str
    metadata: dict
    qos_yaml: str
    type_description_hash: str
    channel_id: int = 0                  # in the file being written
    message_count: int = 0


@dataclass
class _File:
    name: str
    first_ns: int | None = None
    last_ns: int | None = None
    message_count: int = 0
    data_bytes: int = 0                  # of its messages (the chunk in progress is not on disk yet)


class BagWriter:
    """Write one rosbag2 MCAP bag, split over files as rosbag2 splits (`<name>_0.mcap`,
    `<name>_1.mcap`, ...) when a file reaches `max_file_bytes` or spans `max_file_s`.

    Args:
        out_dir: bag folder to create; must not exist or be empty.
        compression: MCAP chunk compression, "none", "zstd" or "lz4".
        chunk_size: bytes per chunk; smaller chunks lose less on a hard kill.
        file_name: the (first) MCAP file's name (default <out-name>_0.mcap, as rosbag2 names it).
        max_file_bytes, max_file_s: split thresholds (0: never), rosbag2's --max-bag-size and
            --max-bag-duration; a file is split before the message that would pass them.
    """

    def __init__(self, out_dir: str | Path, *, compression: str = "none", chunk_size: int = DEFAULT_CHUNK_SIZE,
                 file_name: str | None = None, max_file_bytes: int = 0, max_file_s: float = 0.0):
        self.out_dir = Path(out_dir)
        if self.out_dir.exists() and (not self.out_dir.is_dir() or any(self.out_dir.iterdir())):
            raise BagError(f"{self.out_dir}: output exists; choose another name or remove it")
        if compression not in _COMPRESSION:
            raise BagError(f"unknown compression {compression!r} (choose none, zstd or lz4)")
        if max_file_bytes < 0 or max_file_s < 0:
            raise BagError("split thresholds must be 0 (never) or positive")
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._compression, self._chunk_size = _COMPRESSION[compression], chunk_size
        self._max_file_bytes, self._max_file_ns = int(max_file_bytes), int(max_file_s * 1e9)
        self._first_name = file_name
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._files: list[_File] = []
        self._first_ns: int | None = None
        self._last_ns: int | None = None
        self._closed = False
        self._open_file()
        self._write_metadata()

    @property
    def file_name(self) -> str:
        """The file being written."""
        return self._files[-1].name

    @property
    def file_names(self) -> list[str]:
        return [f.name for f in self._files]

    def _open_file(self) -> None:
        index = len(self._files)
        name = self._first_name if index == 0 and self._first_name else f"{self.out_dir.name}_{index}.mcap"
        self._stream = open(self.out_dir / name, "wb")
        self._writer = Writer(self._stream, chunk_size=self._chunk_size, compression=self._compression)
        self._writer.start(profile="ros2", library="agg rosbag2-compatible writer")
        self._files.append(_File(name))
        self._schemas = {}
        for topic in self._topics.values():          # every file carries every topic's schema and channel
            topic.channel_id = self._register(topic)

    def _register(self, topic: _Topic) -> int:
        schema_id = self._schemas.get(topic.type)
        if schema_id is None:
            schema_id = self._writer.register_schema(name=topic.type, encoding="ros2msg", data=topic.definition.encode())
            self._schemas[topic.type] = schema_id
        return self._writer.register_channel(topic=topic.name, message_encoding="cdr", schema_id=schema_id,
                                             metadata=topic.metadata)

    def _finish_file(self) -> None:
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self._topics.values())

    def add_topic(self, name: str, type_name: str, message_definition: str,
                  offered_qos_profiles: list[QosDict] | None = None, type_description_hash: str = "") -> str:
        """Register a topic; returns its name, the handle for write()."""
        if name in self._topics:
            return name
        qos_yaml = dump_qos_profiles(offered_qos_profiles or [])
        metadata = {"offered_qos_profiles": qos_yaml}
        if type_description_hash:
            metadata["topic_type_hash"] = type_description_hash
        topic = _Topic(name, type_name, message_definition, metadata, qos_yaml, type_description_hash)
        topic.channel_id = self._register(topic)
        self._topics[name] = topic
        return name

    def _should_split(self, log_time_ns: int) -> bool:
        current = self._files[-1]
        if current.message_count == 0:
            return False
        if self._max_file_bytes and current.data_bytes >= self._max_file_bytes:
            return True
        return bool(self._max_file_ns) and current.first_ns is not None and \
            log_time_ns - current.first_ns >= self._max_file_ns

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        if self._should_split(log_time_ns):
            self._finish_file()
            self._open_file()
            self._write_metadata()
        entry = self._topics[topic]
        self._writer.add_message(channel_id=entry.channel_id, log_time=log_time_ns, data=data,
                                 publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
                                 sequence=entry.message_count)
        entry.message_count += 1
        current = self._files[-1]
        current.message_count += 1
        current.data_bytes += len(data)
        current.first_ns = log_time_ns if current.first_ns is None else min(current.first_ns, log_time_ns)
        current.last_ns = log_time_ns if current.last_ns is None else max(current.last_ns, log_time_ns)
        if self._first_ns is None or log_time_ns < self._first_ns:
            self._first_ns = log_time_ns
        if self._last_ns is None or log_time_ns > self._last_ns:
            self._last_ns = log_time_ns

    def flush(self) -> None:
        self._stream.flush()

    def checkpoint(self) -> None:
        """Close the chunk in progress, sync the file to disk and bring metadata.yaml up to
        date: what is recorded so far survives a kill or a power cut."""
        if self._closed:
            return
        self._writer.flush()          # writes the open chunk (none when it is empty)
        os.fsync(self._stream.fileno())
        self._write_metadata()

    def close(self) -> None:
        """Finish the MCAP file and write metadata.yaml. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._finish_file()
        self._write_metadata()

    def _write_metadata(self) -> None:
        start = self._first_ns or 0
        duration = (self._last_ns - start) if self._last_ns is not None else 0
        info = {
            "version": 9,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type, "serialization_format": "cdr",
                                    "offered_qos_profiles": t.qos_yaml,
                                    "type_description_hash": t.type_description_hash},
                 "message_count": t.message_count}
                for t in self._topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": self.file_names,
            "files": [{"path": f.name, "starting_time": {"nanoseconds_since_epoch": f.first_ns or 0},
                       "duration": {"nanoseconds": (f.last_ns - f.first_ns) if f.last_ns is not None else 0},
                       "message_count": f.message_count} for f in self._files],
            "custom_data": {},
            "ros_distro": "jazzy",
        }
        text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
        tmp = self.out_dir / "metadata.yaml.tmp"
        tmp.write_text(text)
        tmp.replace(self.out_dir / "metadata.yaml")

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
