"""Reading rosbag2 bags stored as MCAP: one file, a folder, or a bag split over files.

The `mcap` reader is used rather than rosbags' because it reads every MCAP writer's output
(rosbags' reader returns no messages from bags written by the mcap Go tool). A file whose
summary is missing (a recorder killed mid-write) or whose tail is truncated is read record
by record up to the last intact one; the damage is reported as a BagError after every
readable message has been yielded, so nothing intact is lost.
"""

from __future__ import annotations

import heapq
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import yaml
import zstandard
from agg_core.errors import BagError, TopicNotFoundError
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

from agg_tools.bag.qos import QosDict, parse_qos_profiles

__all__ = ["BagMessage", "BagReader", "TopicInfo"]


@dataclass
class TopicInfo:
    """One topic of a bag. message_definition is the schema text (ros2msg) or ''."""

    name: str
    type: str
    serialization_format: str = "cdr"
    offered_qos_profiles: list[QosDict] = field(default_factory=list)
    message_count: int = 0
    type_description_hash: str = ""
    message_definition: str = ""
    schema_encoding: str = ""


@dataclass(frozen=True)
class BagMessage:
    topic: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


# Errors the mcap library and the OS raise on damaged files. CRC mismatches are ValueError.
# Decompressors raise their own errors (zstd.ZstdError, lz4's RuntimeError).
_READ_ERRORS = (McapError, EOFError, ValueError, OSError, KeyError, IndexError, AssertionError, struct.error,
                RuntimeError, zstandard.ZstdError)


@dataclass
class _FileState:
    path: Path
    summary: Any = None
    damage: str = ""  # why the file cannot be read in full


class BagReader:
    """A rosbag2 bag on disk (read only).

    Args:
        path: a bag folder (with or without metadata.yaml) or one .mcap file.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"{self.path}: no such bag")
        self.metadata: dict[str, Any] | None = None
        self.files = self._resolve_files()
        self._states = [self._inspect(p) for p in self.files]
        self.topics: dict[str, TopicInfo] = {}
        self._collect_topics()

    # -- discovery ---------------------------------------------------------------------------
    def _resolve_files(self) -> list[Path]:
        if self.path.is_file():
            if self.path.name == "metadata.yaml":
                self.path = self.path.parent
            elif self.path.suffix == ".db3":
                raise BagError(f"{self.path}: a sqlite3 bag: convert it once with "
                               f"'agg bag convert {self.path.parent} --out NEW_BAG' and play that")
            else:
                return [self.path]
        metadata_file = self.path / "metadata.yaml"
        if metadata_file.is_file():
            try:
                document = yaml.safe_load(metadata_file.read_text())
                self.metadata = document["rosbag2_bagfile_information"]
            except (yaml.YAMLError, KeyError, TypeError) as error:
                raise BagError(f"{metadata_file}: not a rosbag2 metadata file ({error})") from None
            storage = self.metadata.get("storage_identifier", "mcap")
            if storage != "mcap":
                raise BagError(f"{self.path}: storage '{storage}' is not played here, only mcap: convert it once "
                               f"with 'agg bag convert {self.path} --out NEW_BAG'")
            files = [self.path / name for name in self.metadata.get("relative_file_paths", [])]
            missing = [str(p) for p in files if not p.is_file()]
            if missing:
                raise BagError(f"{self.path}: files listed in metadata.yaml are missing: {', '.join(missing)}")
            if files:
                return files
        files = sorted(self.path.glob("*.mcap"))
        if not files:
            raise BagError(f"{self.path}: no .mcap files in the bag folder")
        return files

    @staticmethod
    def _inspect(path: Path) -> _FileState:
        state = _FileState(path)
        try:
            with open(path, "rb") as stream:
                state.summary = SeekingReader(stream).get_summary()
        except _READ_ERRORS as error:
            state.damage = _describe(error)
        if state.summary is None and not state.damage:
            state.damage = "no summary section"
        if state.damage:
            _check_magic(path)
        return state

    def _collect_topics(self) -> None:
        if self.metadata:
            for entry in self.metadata.get("topics_with_message_count", []):
                meta = entry.get("topic_metadata", {})
                try:
                    qos = parse_qos_profiles(meta.get("offered_qos_profiles", ""))
                except (ValueError, yaml.YAMLError) as error:
                    raise BagError(f"{self.path}: bad QoS of topic {meta.get('name')}: {error}") from None
                self.topics[meta["name"]] = TopicInfo(
                    name=meta["name"], type=meta.get("type", ""),
                    serialization_format=meta.get("serialization_format", "cdr"),
                    offered_qos_profiles=qos, message_count=int(entry.get("message_count", 0)),
                    type_description_hash=meta.get("type_description_hash", "") or "")
        counted_from_files = not self.metadata
        for state in self._states:
            if state.summary is not None:
                channels, schemas = state.summary.channels, state.summary.schemas
                counts = state.summary.statistics.channel_message_counts if state.summary.statistics else {}
            else:
                channels, schemas, counts = self._scan_definitions(state.path)
            for channel_id, channel in channels.items():
                schema = schemas.get(channel.schema_id)
                info = self.topics.get(channel.topic)
                if info is None:
                    try:
                        qos = parse_qos_profiles(channel.metadata.get("offered_qos_profiles", ""))
                    except (ValueError, yaml.YAMLError):
                        qos = []
                    info = self.topics[channel.topic] = TopicInfo(
                        name=channel.topic, type=schema.name if schema else "",
                        serialization_format=channel.message_encoding, offered_qos_profiles=qos,
                        type_description_hash=channel.metadata.get("topic_type_hash", ""))
                    counted_from_files = True
                if schema is not None and not info.message_definition:
                    info.message_definition = schema.data.decode("utf-8", errors="replace")
                    info.schema_encoding = schema.encoding
                if counted_from_files:
                    info.message_count += int(counts.get(channel_id, 0))

    @staticmethod
    def _scan_definitions(path: Path) -> tuple[dict[int, Channel], dict[int, Schema], dict[int, int]]:
        channels: dict[int, Channel] = {}
        schemas: dict[int, Schema] = {}
        counts: dict[int, int] = {}
        with open(path, "rb") as stream:
            try:
                for record in StreamReader(stream).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
            except _READ_ERRORS:
                pass  # reported when the messages are read
        return channels, schemas, counts

    # -- properties ----------------------------------------------------------------------------
    @property
    def damaged_files(self) -> dict[Path, str]:
        """Files whose summary could not be read, with the reason (their messages may still be)."""
        return {s.path: s.damage for s in self._states if s.damage and s.damage != "no summary section"}

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    def time_bounds_ns(self) -> tuple[int, int]:
        """(first, last) log time in ns: from the files' statistics, which describe the data
        as written (some writers' metadata.yaml disagree with it), else from metadata.yaml,
        else by reading the messages."""
        starts, ends = [], []
        for state in self._states:
            stats = state.summary.statistics if state.summary is not None else None
            if stats and stats.message_count:
                starts.append(stats.message_start_time)
                ends.append(stats.message_end_time)
        if starts and len(starts) == len(self._states):
            return min(starts), max(ends)
        if self.metadata and "starting_time" in self.metadata and not self.damaged_files:
            start = int(self.metadata["starting_time"].get("nanoseconds_since_epoch", 0))
            duration = int(self.metadata.get("duration", {}).get("nanoseconds", 0))
            return start, start + duration
        times = []
        try:
            times.extend(m.log_time_ns for m in self.messages())
        except BagError:
            pass  # bounds of the readable part; the damage is reported when playing
        return (min(times), max(times)) if times else (0, 0)

    # -- messages ------------------------------------------------------------------------------
    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages of all files merged in log-time order (ties keep file order).

        Raises:
            BagError: after the last readable message, when a file is truncated or corrupted.
        """
        wanted = set(topics) if topics is not None else None
        if wanted is not None:
            unknown = sorted(wanted - set(self.topics))
            if unknown:
                raise TopicNotFoundError(f"{self.path}: no topic {', '.join(unknown)} in the bag "
                                         f"(it has {', '.join(sorted(self.topics)) or 'none'})")
        damage: list[str] = []
        streams = [self._file_messages(state, wanted, start_ns, end_ns, damage) for state in self._states]
        if len(streams) == 1:
            yield from streams[0]
        else:
            yield from heapq.merge(*streams, key=lambda m: m.log_time_ns)
        if damage:
            raise BagError("; ".join(damage))

    def _file_messages(self, state: _FileState, wanted: set[str] | None, start_ns: int | None,
                       end_ns: int | None, damage: list[str]) -> Iterator[BagMessage]:
        def keep(topic: str, log_time: int) -> bool:
            return ((wanted is None or topic in wanted) and (start_ns is None or log_time >= start_ns)
                    and (end_ns is None or log_time <= end_ns))

        with open(state.path, "rb") as stream:
            if state.summary is not None:
                reader = SeekingReader(stream)
                try:
                    for _schema, channel, message in reader.iter_messages(
                            topics=list(wanted) if wanted is not None else None, starting_at=start_ns,
                            ending_at=end_ns, log_time_order=True):
                        yield BagMessage(channel.topic, message.log_time, message.publish_time, message.data)
                except _READ_ERRORS as error:
                    damage.append(f"{state.path}: corrupted ({_describe(error)})")
                return
            yield from self._stream_messages(state, stream, keep, damage)

    @staticmethod
    def _stream_messages(state: _FileState, stream: IO[bytes], keep, damage: list[str]) -> Iterator[BagMessage]:
        """Record-by-record reading of a file without an intact summary."""
        channels: dict[int, str] = {}
        count = 0
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    topic = channels.get(record.channel_id)
                    if topic is not None and keep(topic, record.log_time):
                        count += 1
                        yield BagMessage(topic, record.log_time, record.publish_time, record.data)
        except _READ_ERRORS as error:
            damage.append(f"{state.path}: truncated or corrupted after {count} readable messages "
                          f"({_describe(error)})")
            return
        if state.damage and state.damage != "no summary section":
            damage.append(f"{state.path}: incomplete ({state.damage}); read {count} messages")


def _describe(error: BaseException) -> str:
    text = str(error).strip()
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _check_magic(path: Path) -> None:
    with open(path, "rb") as stream:
        head = stream.read(8)
    if head != b"\x89MCAP0\r\n":
        raise BagError(f"{path}: not an MCAP file (bad magic bytes)")
