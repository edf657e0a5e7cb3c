"""A run's log as one: every segment file read, their channels joined, messages in time order.

:func:`scan_log` reads all the segment files of a run (swingstrike.logs.segments) as one
LogScan, :func:`iter_ordered` gives the messages of the good units in log-time order, and
:func:`iter_decoded` decodes them from the schemas stored in the files.
"""

from __future__ import annotations

import dataclasses
import heapq
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from google.protobuf.message import Message as ProtoMessage
from mcap.records import Channel, Message, Schema

from swingstrike.logs.decoding import SchemaDecoder, SchemaError
from swingstrike.logs.reader import LogScan, MessageHook, remap_channels, scan_file
from swingstrike.logs.segments import LogError, find_segments


def scan_log(path: str | Path, on_message: MessageHook | None = None) -> LogScan:
    """Read the whole log at ``path``: every segment file :func:`find_segments` names, as one.

    A log of one file is :func:`scan_file`'s scan of it. A log of several is one LogScan
    whose channels and schemas are the union of the files' (a channel that is the same
    topic, encoding and schema in two files is one channel of the log) and whose units are
    every file's; ``segments`` holds each file's own scan, and :func:`iter_ordered` gives
    the messages of all of them in log-time order. Each file is read up to its damage like
    a single file (a SIGKILLed recorder's cut tail included); a segment file that is not
    MCAP at all (empty: killed before it wrote its header) is listed in ``unreadable`` and
    skipped. ``on_message`` sees every message with the log's channel, file by file.
    Raises LogError when no file of the log can be read.
    """
    paths = find_segments(path)
    if len(paths) == 1:
        return scan_file(paths[0], on_message)
    return _SegmentMerger(on_message).scan(paths)


class _SegmentIds:
    """Maps one segment file's schema and channel ids to the log's (see :class:`_SegmentMerger`).

    The first file keeps its own ids, so a log of one file and the first segment of a log of
    several read alike. A later file's schema or channel that is the same as one already in
    the log (same content; same topic, encoding and schema) takes that one's id; otherwise
    its own id plus an offset above every id the log has so far.
    """

    def __init__(self, log: LogScan, keys: _LogKeys, first: bool) -> None:
        self.log = log
        self.keys = keys
        self.first = first
        referenced = max((c.schema_id for c in log.channels.values()), default=0)
        self.schema_offset = 0 if first else max(max(log.schemas, default=0), referenced)
        self.channel_offset = 0 if first else max(log.channels, default=0)
        self.channels: dict[int, int] = {}       # file channel id -> log channel id

    def schema_id(self, schema: Schema | None, file_schema_id: int) -> int:
        if self.first:
            if schema is not None:
                self.log.schemas.setdefault(file_schema_id, schema)
                self.keys.schemas.setdefault((schema.name, schema.encoding, schema.data),
                                             file_schema_id)
            return file_schema_id
        if schema is None:    # no schema, or one defined in a lost chunk
            return 0
        key = (schema.name, schema.encoding, schema.data)
        sid = self.keys.schemas.get(key)
        if sid is None:
            sid = self.schema_offset + schema.id
            self.keys.schemas[key] = sid
            self.log.schemas[sid] = dataclasses.replace(schema, id=sid)
        return sid

    def channel(self, channel: Channel, schema: Schema | None) -> Channel:
        """The log's channel for one of the file's channels."""
        cid = self.channels.get(channel.id)
        if cid is not None:
            return self.log.channels[cid]
        sid = self.schema_id(schema, channel.schema_id)
        key = (channel.topic, channel.message_encoding, sid)
        if self.first:
            cid = channel.id
            self.log.channels[cid] = channel
            self.keys.channels.setdefault(key, cid)
        else:
            cid = self.keys.channels.get(key)
            if cid is None:
                cid = self.channel_offset + channel.id
                self.keys.channels[key] = cid
                self.log.channels[cid] = dataclasses.replace(channel, id=cid, schema_id=sid)
        self.channels[channel.id] = cid
        return self.log.channels[cid]


@dataclass
class _LogKeys:
    """Content keys of the log's schemas and channels so far, to their ids."""

    schemas: dict[tuple[str, str, bytes], int] = field(default_factory=dict)
    channels: dict[tuple[str, str, int], int] = field(default_factory=dict)


class _SegmentMerger:
    """Scans the segment files of one log in order into one LogScan (see :func:`scan_log`)."""

    def __init__(self, hook: MessageHook | None) -> None:
        self.hook = hook
        self.keys = _LogKeys()

    def scan(self, paths: list[Path]) -> LogScan:
        log: LogScan | None = None
        unreadable: list[str] = []
        first_error: LogError | None = None
        scans: list[LogScan] = []
        for path in paths:
            if log is None:
                log = LogScan(path=path, size=0)
            ids = _SegmentIds(log, self.keys, first=not scans)
            try:
                scan = scan_file(path, self._hook(ids, log))
            except LogError as exc:
                unreadable.append(str(exc))
                first_error = first_error or exc
                continue
            if not scans:
                log.path, log.header = scan.path, scan.header
            scans.append(scan)
            self._add(log, scan, ids)
        if not scans:
            assert first_error is not None
            raise first_error
        assert log is not None
        log.segments, log.unreadable = scans, unreadable
        log.size = sum(s.size for s in scans)
        log.stop_offset = log.size - sum(s.lost_bytes for s in scans)
        last = scans[-1]
        log.footer, log.closing_magic = last.footer, all(s.closing_magic for s in scans)
        log.data_end = all(s.data_end for s in scans)
        unfinished = [f"{s.path.name}: {s.stop_reason}" for s in scans if not s.finalised]
        log.stop_reason = ("; ".join(unfinished) if unfinished
                           else f"{len(scans)} segments, each complete")
        log.problems += [f"segment not read: {u}" for u in unreadable]
        return log

    def _hook(self, ids: _SegmentIds, log: LogScan) -> MessageHook | None:
        user = self.hook
        if user is None:
            return None

        def on_message(channel: Channel, schema: Schema | None, msg: Message) -> None:
            ch = ids.channel(channel, schema)
            if ch.id != msg.channel_id:
                msg = dataclasses.replace(msg, channel_id=ch.id)
            user(ch, log.schema_of(ch), msg)

        return on_message

    @staticmethod
    def _add(log: LogScan, scan: LogScan, ids: _SegmentIds) -> None:
        for sid, schema in sorted(scan.schemas.items()):
            ids.schema_id(schema, sid)
        for _, channel in sorted(scan.channels.items()):
            ids.channel(channel, scan.schema_of(channel))
        cmap = None if ids.first else dict(ids.channels)
        for u in scan.units:
            counts = u.channel_counts if cmap is None else {
                cmap[c]: n for c, n in u.channel_counts.items() if c in cmap}
            loose = (u.loose if cmap is None or u.loose is None else remap_channels(u.loose, cmap))
            log.units.append(dataclasses.replace(u, index=len(log.units), path=scan.path,
                                                 channel_map=cmap, channel_counts=counts,
                                                 loose=loose))
        for cid, st in scan.stats.items():
            mine = log.stats.get(ids.channels.get(cid, cid))
            if mine is None:
                log.stats[ids.channels.get(cid, cid)] = dataclasses.replace(st)
            elif st.messages:
                if mine.messages == 0:
                    mine.first_ns, mine.last_ns = st.first_ns, st.last_ns
                    mine.first_publish_ns, mine.last_publish_ns = (st.first_publish_ns,
                                                                   st.last_publish_ns)
                mine.messages += st.messages
                mine.bytes += st.bytes
                mine.first_ns, mine.last_ns = min(mine.first_ns, st.first_ns), max(mine.last_ns, st.last_ns)
                mine.first_publish_ns = min(mine.first_publish_ns, st.first_publish_ns)
                mine.last_publish_ns = max(mine.last_publish_ns, st.last_publish_ns)
        log.metadata += scan.metadata
        log.attachments += scan.attachments
        log.chunk_indexes += scan.chunk_indexes
        log.orphans += scan.orphans
        log.invalid = log.invalid or scan.invalid
        log.problems += [f"{scan.path.name}: {p}" for p in scan.problems]


def iter_ordered(scan: LogScan, channel_ids: Iterable[int] | None = None,
                 start_ns: int | None = None, end_ns: int | None = None
                 ) -> Iterator[tuple[Channel, Message]]:
    """Messages of the good units in log-time order (file order among equal times).

    Only ``channel_ids`` (all when None) with ``start_ns <= log_time < end_ns``. Units
    are opened lazily, in order of their start time, so memory holds only the chunks
    whose time ranges overlap.
    """
    wanted = None if channel_ids is None else set(channel_ids)
    units = [u for u in scan.good_units
             if (wanted is None or wanted & u.channel_counts.keys())
             and (start_ns is None or u.end_ns >= start_ns)
             and (end_ns is None or u.start_ns < end_ns)]
    units.sort(key=lambda u: (u.start_ns, u.index))
    heap: list[tuple[int, int, int, Message]] = []
    i = 0
    while i < len(units) or heap:
        if i < len(units) and (not heap or units[i].start_ns <= heap[0][0]):
            unit = units[i]
            for pos, msg in enumerate(scan.load(unit)):
                if ((wanted is None or msg.channel_id in wanted)
                        and msg.channel_id in scan.channels
                        and (start_ns is None or msg.log_time >= start_ns)
                        and (end_ns is None or msg.log_time < end_ns)):
                    heapq.heappush(heap, (msg.log_time, unit.index, pos, msg))
            i += 1
            continue
        _, _, _, msg = heapq.heappop(heap)
        yield scan.channels[msg.channel_id], msg


def iter_decoded(path: str | Path) -> Iterator[tuple[str, str, int, ProtoMessage]]:
    """(topic, schema name, log time, message) for every message, decoded from the file's schemas."""
    scan = scan_log(path)
    decoder = SchemaDecoder()
    for channel, msg in iter_ordered(scan):
        schema = scan.schema_of(channel)
        if schema is None:
            raise SchemaError(f"{channel.topic}: channel without a schema")
        yield channel.topic, schema.name, msg.log_time, decoder.decode(schema, msg.data)


