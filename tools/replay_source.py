"""The reading half of replay: a recorded log with a selection of topics and a time window.

:class:`ReplaySource` scans a log (all its segments), says what it lacks (damage, unknown or
older schemas), applies a :class:`Selection` (patterns, the kinds held back by default:
swingstrike.tools.replay_topics) and yields the selected messages in log-time order, camera
frames with their pixels restored, as :class:`LoggedMessage`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from google.protobuf import descriptor_pb2
from google.protobuf.message import DecodeError

from swingstrike.logs.frames import FrameRestorer, iter_restored
from swingstrike.logs.merged import scan_log
from swingstrike.logs.reader import LogScan
from swingstrike.logs.segments import LogError
from swingstrike.tools.replay_topics import (HELD_ACTUATOR, HELD_DERIVED, HELD_SYSTEM,
                                             has_wildcard, is_actuator_topic, is_derived_topic,
                                             is_system_topic, topic_matches)


class LoggedMessage(NamedTuple):
    """One recorded message as replay sees it."""

    topic: str
    schema: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


# -- schemas ------------------------------------------------------------------------------------

def schema_difference(stored: bytes, name: str) -> str | None:
    """None when a log's descriptor set for ``name`` equals the current swingstrike.msgs one."""
    from swingstrike.msgs import file_descriptor_set  # noqa: PLC0415

    current = descriptor_pb2.FileDescriptorSet.FromString(file_descriptor_set(name))
    try:
        old = descriptor_pb2.FileDescriptorSet.FromString(stored)
    except DecodeError:
        return "its stored descriptor set does not parse"
    cur = {f.name: f for f in current.file}
    was = {f.name: f for f in old.file}
    changed = sorted(n for n in cur.keys() | was.keys() if cur.get(n) != was.get(n))
    return None if not changed else "differs in " + ", ".join(changed)


# -- what to replay -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Selection:
    """Which topics and which time range of a log to read."""

    topics: tuple[str, ...] = ()        # patterns; empty = every topic
    exclude: tuple[str, ...] = ()
    include_system: bool = False        # heartbeats, logs, liveliness
    include_derived: bool = False       # the recorder's Foxglove images of the frames
    start_s: float = 0.0                # from the log's first message
    duration_s: float | None = None
    # Leave out the actuator and command topics (is_actuator_topic) unless one is named
    # exactly in ``topics``. run_replay, which publishes into a possibly running stand,
    # always sets it; reading a log (iter_log) and --replace (a private hub) do not.
    hold_back_actuators: bool = False


@dataclass
class ReplayTopic:
    """One (topic, schema) of the log and whether it is replayed."""

    topic: str
    schema: str
    channel_ids: list[int]
    messages: int                       # in the whole readable log
    selected: bool = False
    skipped: str = ""                   # why a selected topic cannot be replayed
    outdated: str = ""                  # how its schema differs from the current one
    held_back: str = ""                 # why a topic the patterns chose is left out by default
    excluded: bool = False              # by --exclude


class ReplaySource:
    """A scanned log with a selection applied: the reading half of replay.

    ``messages()`` iterates the selected messages in log-time order; ``warnings`` says
    what the log lacks (damage, unknown or older schemas) and must be shown before
    replaying. Raises LogError for a log or selection that cannot be replayed.
    """

    def __init__(self, path: str | Path, selection: Selection = Selection(), *,
                 strict: bool = False, scan: LogScan | None = None) -> None:
        self.path = Path(path)
        self.selection = selection
        self.scan = scan if scan is not None else scan_log(self.path)
        self.warnings: list[str] = []
        self.restorer = FrameRestorer(self.scan)
        scan = self.scan
        if scan.message_count == 0:
            raise LogError(f"{self.path}: no readable message ({scan.stop_reason})")
        self._damage(strict)
        self.topics = self._topics()
        self._select()
        self._check_schemas()
        if not self.replayed:
            raise LogError(f"{self.path}: nothing to replay: every selected topic was skipped")
        self._window()

    # -- construction steps -------------------------------------------------------------------
    def _damage(self, strict: bool) -> None:
        """Warnings for what each file of the log lacks (a log of several segment files is
        read file by file, each up to its damage); --strict refuses any."""
        scan = self.scan
        t0 = scan.start_ns
        notes = []
        for f in scan.files:
            if not f.finalised:
                tail = f.tail
                cut = ""
                if tail is not None and tail.start_ns is not None:
                    cut = (f"; the cut chunk held log time {(tail.start_ns - t0) * 1e-9:.3f}"
                           f"..{(tail.end_ns - t0) * 1e-9:.3f} s")  # type: ignore[operator]
                upto = (f", up to log time {(f.end_ns - t0) * 1e-9:.3f} s," if f.message_count
                        else "")
                notes.append(f"{f.path} is not finalised ({f.stop_reason}{cut}): only its "
                             f"{len(f.good_units)} complete chunks{upto} are replayed")
            for u in f.bad_units:
                notes.append(f"{f.path}: chunk at offset {u.offset} is unreadable ({u.status}); "
                             f"log time {(u.start_ns - t0) * 1e-9:.3f}.."
                             f"{(u.end_ns - t0) * 1e-9:.3f} s is missing from the replay")
            if f.orphans:
                notes.append(f"{f.path}: {f.orphans} messages whose channel definition was "
                             "lost are not replayed")
        notes += [f"segment not read: {why}" for why in scan.unreadable]
        if notes and strict:
            raise LogError(notes[0] + " (--strict refuses damaged logs)")
        self.warnings += notes
        with_messages = [f for f in scan.files if f.message_count]
        for before, after in zip(with_messages, with_messages[1:]):
            if after.start_ns > before.end_ns:
                self.warnings.append(
                    f"log time {(before.end_ns - t0) * 1e-9:.3f}..{(after.start_ns - t0) * 1e-9:.3f} s "
                    f"is not in the log: {before.path.name} ends and {after.path.name} begins "
                    "there (the recorder was restarted)")

    def _topics(self) -> list[ReplayTopic]:
        scan = self.scan
        by_key: dict[tuple[str, str], ReplayTopic] = {}
        for cid, ch in sorted(scan.channels.items()):
            schema = scan.schema_of(ch)
            key = (ch.topic, schema.name if schema else "")
            st = scan.stats.get(cid)
            rt = by_key.setdefault(key, ReplayTopic(ch.topic, key[1], [], 0))
            rt.channel_ids.append(cid)
            rt.messages += st.messages if st else 0
        return sorted(by_key.values(), key=lambda t: (t.topic, t.schema))

    def _select(self) -> None:
        sel = self.selection
        names = sorted({t.topic for t in self.topics})
        unmatched = [p for p in sel.topics if not any(topic_matches(p, t) for t in names)]
        if unmatched:
            raise LogError(f"{self.path}: no topic matches {', '.join(unmatched)}; the log has: "
                           + ", ".join(names))
        for p in sel.exclude:
            if not any(topic_matches(p, t) for t in names):
                self.warnings.append(f"--exclude {p} matches no topic of the log")
        held_back = []
        for t in self.topics:
            chosen = not sel.topics or any(topic_matches(p, t.topic) for p in sel.topics)
            named = t.topic in sel.topics and not has_wildcard(t.topic)
            if (chosen and sel.hold_back_actuators and is_actuator_topic(t.topic)
                    and not named):
                chosen = False
                t.held_back = HELD_ACTUATOR
                held_back.append(f"{t.topic} (actuator or command topic: name it exactly "
                                 "in --topics)")
            if chosen and is_system_topic(t.topic) and not (sel.include_system or named):
                chosen = False
                t.held_back = HELD_SYSTEM
                held_back.append(f"{t.topic} (--include-system)")
            if (chosen and is_derived_topic(t.topic, t.schema)
                    and not (sel.include_derived or named)):
                chosen = False
                t.held_back = HELD_DERIVED
                held_back.append(f"{t.topic} (--include-derived)")
            if chosen and any(topic_matches(p, t.topic) for p in sel.exclude):
                chosen = False
                t.excluded = True
            t.selected = chosen
        if not any(t.selected for t in self.topics):
            extra = (f"; left out by default: {', '.join(held_back)}" if held_back else "")
            raise LogError(f"{self.path}: nothing to replay: the filters leave no topic{extra}")

    def _check_schemas(self) -> None:
        from swingstrike.msgs import UnknownSchema, message_class  # noqa: PLC0415

        scan = self.scan
        for t in self.topics:
            if not t.selected:
                continue
            ch = scan.channels[t.channel_ids[0]]
            schema = scan.schema_of(ch)
            if ch.message_encoding != "protobuf":
                t.skipped = f"message encoding {ch.message_encoding!r}, not protobuf"
            elif schema is None:
                t.skipped = "no schema stored for it"
            elif schema.encoding != "protobuf":
                t.skipped = f"schema encoding {schema.encoding!r}, not protobuf"
            else:
                try:
                    message_class(schema.name)
                except UnknownSchema:
                    t.skipped = f"unknown schema {schema.name!r} (not a swingstrike.msgs type)"
                else:
                    t.outdated = schema_difference(schema.data, schema.name) or ""
            if t.skipped:
                self.warnings.append(f"{t.topic}: {t.skipped}; topic skipped")
            elif t.outdated:
                self.warnings.append(f"{t.topic}: schema {t.schema} recorded with an older or "
                                     f"different definition ({t.outdated}); replayed as "
                                     "recorded, consumers decode it with the current one")

    def _window(self) -> None:
        sel = self.selection
        scan = self.scan
        span_s = (scan.end_ns - scan.start_ns) * 1e-9
        if sel.start_s < 0:
            raise LogError(f"--start must be >= 0, got {sel.start_s:g}")
        if sel.duration_s is not None and sel.duration_s <= 0:
            raise LogError(f"--duration must be positive, got {sel.duration_s:g}")
        if sel.start_s > span_s:
            raise LogError(f"--start {sel.start_s:g} s is past the end of {self.path} "
                           f"(its readable part lasts {span_s:.3f} s)")
        self.start_ns = scan.start_ns + round(sel.start_s * 1e9)
        self.end_ns: int | None = (None if sel.duration_s is None
                                   else self.start_ns + round(sel.duration_s * 1e9))

    # -- reading ------------------------------------------------------------------------------
    @property
    def held_back(self) -> list[ReplayTopic]:
        """Topics the patterns chose but the defaults leave out (each with its reason)."""
        return [t for t in self.topics if t.held_back]

    def summary(self) -> list[str]:
        """What is replayed and what is not, and why: one line per kind, for the terminal."""
        lines = []
        if self.replayed:
            lines.append("replayed: " + ", ".join(f"{t.topic} ({t.messages})"
                                                  for t in self.replayed))
        reasons: dict[str, list[str]] = {}
        for t in self.held_back:
            reasons.setdefault(t.held_back, []).append(t.topic)
        for why in (HELD_ACTUATOR, HELD_SYSTEM, HELD_DERIVED):
            if why in reasons:
                lines.append(f"held back ({why}): " + ", ".join(reasons[why]))
        skipped = [t for t in self.topics if t.selected and t.skipped]
        if skipped:
            lines.append("skipped: " + ", ".join(f"{t.topic} ({t.skipped})" for t in skipped))
        excluded = [t.topic for t in self.topics if t.excluded]
        if excluded:
            lines.append("excluded (--exclude): " + ", ".join(excluded))
        others = [t.topic for t in self.topics
                  if not (t.selected or t.held_back or t.excluded)]
        if others:
            lines.append(f"not chosen by --topics: {len(others)} topics")
        return lines

    @property
    def replayed(self) -> list[ReplayTopic]:
        """The selected topics that will be published."""
        return [t for t in self.topics if t.selected and not t.skipped]

    @property
    def span_ns(self) -> int:
        """Log time the window covers (to the last readable message when open-ended)."""
        end = self.scan.end_ns + 1 if self.end_ns is None else self.end_ns
        return max(0, min(end, self.scan.end_ns + 1) - self.start_ns)

    def messages(self) -> Iterator[LoggedMessage]:
        """The selected messages in log-time order, frames with their pixels.

        The recorder writes a frame's pixels once, in the Foxglove image beside it
        (swingstrike.logs.samples); the frame is rebuilt from the two as the grabber sent it.
        ``unrestored`` counts header-only frames whose image the log lacks (replayed as
        recorded).
        """
        names = {cid: t.schema for t in self.replayed for cid in t.channel_ids}
        self.restorer = FrameRestorer(self.scan)
        for ch, msg in iter_restored(self.scan, names.keys(), self.start_ns, self.end_ns,
                                     self.restorer):
            yield LoggedMessage(ch.topic, names[msg.channel_id], msg.data, msg.log_time,
                                msg.publish_time)


def iter_log(path: str | Path, selection: Selection = Selection()) -> Iterator[LoggedMessage]:
    """(topic, schema name, payload, log time, publish time) of the selected messages, in log-time order."""
    return ReplaySource(path, selection).messages()
