"""Pairing of frames from several sensors by stamp (what message_filters' approximate-time
synchroniser does; no message_filters wheel exists for this ROS 2 install, and the policy
here also accounts for every frame it does not pair).

Frames join the open group whose stamp is within `tolerance_ns` of theirs; a group is
complete when every stream has a frame. A group still incomplete once a frame
`timeout_ns` newer has arrived is expired (the missing streams are named), and a frame no
newer than the last group already decided (out of order, or a duplicate) is late. Nothing is dropped silently: every
frame ends in a complete group, an expired group, or the `late` list.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["FrameGroup", "PairingEvents", "StampPairer"]


@dataclass
class FrameGroup:
    stamp_ns: int                                   # stamp of the first frame of the group
    frames: dict[str, tuple[int, Any]] = field(default_factory=dict)   # stream -> (stamp, item)

    def missing(self, streams) -> list[str]:
        return [s for s in streams if s not in self.frames]


@dataclass
class PairingEvents:
    complete: list[FrameGroup] = field(default_factory=list)
    expired: list[FrameGroup] = field(default_factory=list)
    late: list[tuple[str, int, Any]] = field(default_factory=list)        # (stream, stamp, item)
    duplicate: list[tuple[str, int, Any]] = field(default_factory=list)   # a second frame for a stream in a group


class StampPairer:
    def __init__(self, streams: list[str], tolerance_ns: int, timeout_ns: int | None = None):
        if tolerance_ns < 0:
            raise ValueError(f"tolerance must not be negative, got {tolerance_ns} ns")
        self.streams = list(streams)
        self.tolerance_ns = int(tolerance_ns)
        self.timeout_ns = int(timeout_ns if timeout_ns is not None else max(tolerance_ns, 1))
        self.open: list[FrameGroup] = []
        self.decided_until_ns: int | None = None      # newest stamp of a group completed or expired
        self.newest_ns: int | None = None

    def add(self, stream: str, stamp_ns: int, item: Any) -> PairingEvents:
        if stream not in self.streams:
            raise KeyError(f"unknown stream {stream!r} (streams: {', '.join(self.streams)})")
        events = PairingEvents()
        fits_open = any(abs(g.stamp_ns - stamp_ns) <= self.tolerance_ns and stream not in g.frames for g in self.open)
        if self.decided_until_ns is not None and stamp_ns <= self.decided_until_ns and not fits_open:
            # older than a group already decided: out of order, or a duplicate of it
            events.late.append((stream, stamp_ns, item))
            return events
        self.newest_ns = stamp_ns if self.newest_ns is None else max(self.newest_ns, stamp_ns)
        group = min((g for g in self.open if abs(g.stamp_ns - stamp_ns) <= self.tolerance_ns),
                    key=lambda g: abs(g.stamp_ns - stamp_ns), default=None)
        if group is None:
            group = FrameGroup(stamp_ns)
            self.open.append(group)
            self.open.sort(key=lambda g: g.stamp_ns)
        if stream in group.frames:
            events.duplicate.append((stream, stamp_ns, item))
        else:
            group.frames[stream] = (stamp_ns, item)
            if not group.missing(self.streams):
                self.open.remove(group)
                events.complete.append(group)
                self._decided(group)
        self._expire(events)
        return events

    def flush(self) -> PairingEvents:
        """Expire every open group (end of stream)."""
        events = PairingEvents(expired=list(self.open))
        for group in self.open:
            self._decided(group)
        self.open = []
        return events

    def _decided(self, group: FrameGroup) -> None:
        newest = max(stamp for stamp, _ in group.frames.values()) if group.frames else group.stamp_ns
        self.decided_until_ns = newest if self.decided_until_ns is None else max(self.decided_until_ns, newest)

    def _expire(self, events: PairingEvents) -> None:
        for group in list(self.open):
            if self.newest_ns - group.stamp_ns > self.timeout_ns:
                self.open.remove(group)
                events.expired.append(group)
                self._decided(group)
