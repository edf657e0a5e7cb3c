"""`swingstrike replay`: republish a recorded log over zenoh, byte for byte, paced on its log time.

Safety: a replay joins a stand that may be running, so by default it never publishes the
topics that move the arm or drive the experiment (``topics.ACTUATOR_TOPICS``: setpoints,
arm state, strike plans, experiment commands). They are replayed only when named one by
one in ``--topics`` (a wildcard does not name them), and even then replay refuses, before
publishing anything, while an arm driver is alive on the bus (its heartbeat, liveliness
token or arm state seen within ``ARM_DRIVER_PROBE_S``). ``--replace`` replays into a private
hub of its own (swingstrike.tools.replace) and is not affected.
"""

from __future__ import annotations

import re
import signal
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from google.protobuf import descriptor_pb2
from google.protobuf.message import DecodeError
from rich.console import Console

from swingstrike.runtime import topics as keys
from swingstrike.logs.frames import FrameRestorer, iter_restored
from swingstrike.logs.merged import scan_log
from swingstrike.logs.reader import LogScan
from swingstrike.logs.segments import LogError

if TYPE_CHECKING:
    import zenoh

    from swingstrike.runtime.bus import TypedPublisher
    from swingstrike.runtime.config import BusConfig

SYSTEM_PATTERNS = ("ss/heartbeat/**", "ss/log/**", "ss/alive/**")
# Written by the recorder beside each frame for Foxglove, never sent on the bus.
DERIVED_PATTERNS = ("ss/camera/*/image",)
DERIVED_SCHEMAS = ("foxglove.RawImage", "foxglove.CompressedImage")
FRAME_SCHEMA = "swingstrike.Frame"
# How long replay looks for a live arm driver before publishing actuator topics, s: longer
# than the 1 s heartbeat period, so a live driver's heartbeat is seen even when its
# liveliness token is slow to arrive.
ARM_DRIVER_PROBE_S = 1.5
# Why each kind of topic is held back, and what replays it (the summary and errors say so).
HELD_ACTUATOR = "moves the arm or drives the experiment: replayed only when named exactly in --topics"
HELD_SYSTEM = "system topic: --include-system"
HELD_DERIVED = "the recorder's Foxglove copy of the frames: --include-derived"


class ReplayError(ValueError):
    """Replay cannot start as asked (bus, options); the message is one line."""


class LoggedMessage(NamedTuple):
    """One recorded message as replay sees it."""

    topic: str
    schema: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


# -- topic patterns -----------------------------------------------------------------------------

@lru_cache(maxsize=256)
def pattern_regex(pattern: str) -> re.Pattern[str]:
    """A topic pattern as a regex: ``*`` and ``?`` stay inside one ``/`` level, ``**`` crosses levels.

    So globs (``ss/camera/*/frames``, ``ss/log/*``) and zenoh key expressions
    (``ss/**``, ``ss/**/frames``) both mean what they say; ``[abc]`` classes work as in
    fnmatch. ``a/**`` also matches ``a`` itself, as in zenoh.
    """
    out: list[str] = []
    i, n = 0, len(pattern)
    while i < n:
        if pattern.startswith("/**", i) and (i + 3 == n or pattern[i + 3] == "/"):
            out.append("(?:/.*)?")
            i += 3
        elif pattern.startswith("**", i):
            out.append(".*")
            i += 2
        elif pattern[i] == "*":
            out.append("[^/]*")
            i += 1
        elif pattern[i] == "?":
            out.append("[^/]")
            i += 1
        elif pattern[i] == "[":
            j = i + 1
            if j < n and pattern[j] == "!":
                j += 1
            if j < n and pattern[j] == "]":
                j += 1
            k = pattern.find("]", j)
            if k < 0:
                out.append(re.escape("["))
                i += 1
                continue
            body = pattern[i + 1:k]
            if body.startswith("!"):
                body = "^" + body[1:]
            out.append("[" + body.replace("\\", "\\\\") + "]")
            i = k + 1
        else:
            out.append(re.escape(pattern[i]))
            i += 1
    return re.compile("".join(out) + r"\Z")


def topic_matches(pattern: str, topic: str) -> bool:
    return pattern_regex(pattern).match(topic) is not None


def is_system_topic(topic: str) -> bool:
    """Heartbeats, process logs and liveliness: not replayed unless asked for."""
    return any(topic_matches(p, topic) for p in SYSTEM_PATTERNS)


def is_actuator_topic(topic: str) -> bool:
    """Setpoints, arm state, strike plans, experiment commands (topics.ACTUATOR_TOPICS): what
    would move a live arm or drive a live experiment if replayed."""
    return topic in keys.ACTUATOR_TOPICS


def is_derived_topic(topic: str, schema: str) -> bool:
    """The recorder's Foxglove copy of a camera's frames (ss/camera/NAME/image): not bus traffic."""
    return schema in DERIVED_SCHEMAS and any(topic_matches(p, topic) for p in DERIVED_PATTERNS)


def _has_wildcard(pattern: str) -> bool:
    return any(c in pattern for c in "*?[")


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
            named = t.topic in sel.topics and not _has_wildcard(t.topic)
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
        (procs/recorder.py); the frame is rebuilt from the two as the grabber sent it.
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


# -- pacing -------------------------------------------------------------------------------------

@dataclass
class ReplayStats:
    """What a replay did."""

    published: int = 0
    per_topic: Counter = field(default_factory=Counter)
    loops: int = 0
    wall_s: float = 0.0
    max_late_s: float = 0.0            # worst lag behind the schedule (rate > 0)
    stopped: bool = False              # stop() was called before the end


class Replayer:
    """Paces messages on their log time with a monotonic clock: rate 1 = real time, 0 = flat out."""

    def __init__(self, rate: float = 1.0, *, loop: bool = False,
                 clock: Callable[[], int] = time.monotonic_ns,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if not rate >= 0:
            raise ValueError(f"rate must be >= 0, got {rate}")
        self.rate = rate
        self.loop = loop
        self.clock = clock
        self.sleep = sleep
        self._stop = threading.Event()
        self.stats = ReplayStats()

    def stop(self) -> None:
        """Make the current replay return after the message in hand (any thread, signal handler)."""
        self._stop.set()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def paced(self, messages: Iterable[LoggedMessage], origin_ns: int) -> Iterator[LoggedMessage]:
        """Yield each message when its time comes: ``origin_ns`` of log time is "now"."""
        t0 = self.clock()
        for m in messages:
            if self._stop.is_set():
                return
            if self.rate > 0:
                due = t0 + (m.log_time_ns - origin_ns) / self.rate
                while True:
                    wait_s = (due - self.clock()) * 1e-9
                    if wait_s <= 0 or self._stop.is_set():
                        break
                    self.sleep(min(wait_s, 0.1))
                if self._stop.is_set():
                    return
                self.stats.max_late_s = max(self.stats.max_late_s, (self.clock() - due) * 1e-9)
            yield m

    def run(self, source: ReplaySource, publish: Callable[[LoggedMessage], Any],
            progress: Callable[[LoggedMessage, ReplayStats], Any] | None = None) -> ReplayStats:
        """Publish the source's messages on schedule, once or until stopped with ``loop``."""
        t_start = time.monotonic()
        while not self._stop.is_set():
            for m in self.paced(source.messages(), source.start_ns):
                publish(m)
                self.stats.published += 1
                self.stats.per_topic[m.topic] += 1
                if progress is not None:
                    progress(m, self.stats)
            if self._stop.is_set():
                break
            self.stats.loops += 1
            if not self.loop:
                break
        self.stats.stopped = self._stop.is_set()
        self.stats.wall_s = time.monotonic() - t_start
        return self.stats


# -- the bus side -------------------------------------------------------------------------------

def find_live_arm_driver(session: zenoh.Session, window_s: float = ARM_DRIVER_PROBE_S
                         ) -> str | None:
    """What shows an arm driver alive on the bus, or None after ``window_s`` of looking.

    An arm driver (topics.ARM_DRIVER_PROCESSES: the simulated stand) is alive when its
    liveliness token ``ss/alive/NAME`` is declared, its heartbeat ``ss/heartbeat/NAME``
    arrives, or anyone publishes ``ss/arm/state``. Returns as soon as one is seen; only
    subscribes (publishes nothing).
    """
    if not 0 < window_s <= 10:
        raise ValueError(f"window_s must be in (0, 10] s, got {window_s}")
    import zenoh  # noqa: PLC0415

    from swingstrike.msgs import Heartbeat  # noqa: PLC0415

    seen: list[str] = []
    found = threading.Event()

    def saw(what: str) -> None:
        seen.append(what)
        found.set()

    def on_alive(sample: zenoh.Sample) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        if sample.kind == zenoh.SampleKind.PUT and name in keys.ARM_DRIVER_PROCESSES:
            saw(f"liveliness token {sample.key_expr}")

    def on_heartbeat(sample: zenoh.Sample) -> None:
        try:
            hb = Heartbeat.FromString(sample.payload.to_bytes())
            saw(f"heartbeat of {hb.process or sample.key_expr} (pid {hb.pid})")
        except DecodeError:
            saw(f"heartbeat on {sample.key_expr}")

    def on_arm_state(sample: zenoh.Sample) -> None:
        saw(f"live samples on {sample.key_expr}")

    subs = [session.liveliness().declare_subscriber(keys.ALIVE.format(process="*"), on_alive,
                                                    history=True),
            session.declare_subscriber(keys.ARM_STATE, on_arm_state)]
    subs += [session.declare_subscriber(keys.HEARTBEAT.format(process=name), on_heartbeat)
             for name in keys.ARM_DRIVER_PROCESSES]
    try:
        found.wait(window_s)
    finally:
        for sub in subs:
            try:
                sub.undeclare()
            except Exception:  # noqa: BLE001 - looking must not fail the replay
                pass
    return seen[0] if seen else None


def arm_driver_guard(actuator_topics: list[str], hub: str,
                     window_s: float = ARM_DRIVER_PROBE_S) -> Callable[[zenoh.Session], None]:
    """A BusOutput guard that raises ReplayError when an arm driver is alive on the bus."""
    def guard(session: zenoh.Session) -> None:
        what = find_live_arm_driver(session, window_s)
        if what is not None:
            raise ReplayError(f"refusing to replay {', '.join(actuator_topics)}: a live arm "
                              f"driver is on the bus at {hub} ({what}); nothing was published. "
                              "Stop the stand's arm driver first, or leave these topics out")
    return guard


class BusOutput:
    """A zenoh session of its own that republishes each topic with its schema encoding and data time.

    ``guard(session)``, when given, runs on the open session before any publisher is declared;
    it raises ReplayError to refuse (the session is then closed, nothing was published).
    """

    def __init__(self, bus: BusConfig, topics: Iterable[ReplayTopic], *, hub_listen: bool = False,
                 connect_timeout_s: float = 2.0, shm: bool = False, linger_s: float = 1.0,
                 guard: Callable[[zenoh.Session], None] | None = None) -> None:
        import json  # noqa: PLC0415

        import zenoh  # noqa: PLC0415

        from swingstrike.msgs import message_class  # noqa: PLC0415
        from swingstrike.runtime.bus import TypedPublisher, zenoh_config  # noqa: PLC0415

        conf = zenoh_config(bus, hub=hub_listen)
        if not hub_listen:
            conf.insert_json5("connect/exit_on_failure", json.dumps(True))
            conf.insert_json5("connect/timeout_ms", json.dumps(int(connect_timeout_s * 1000)))
        try:
            self.session: zenoh.Session = zenoh.open(conf)
        except zenoh.ZError as exc:
            if hub_listen:
                raise ReplayError(f"cannot listen on {bus.hub} ({str(exc).split(' at ')[0]}); "
                                  "is a stand running there? Drop --hub-listen to join it") from None
            raise ReplayError(f"no hub listening on {bus.hub}: start the stand (swingstrike run) "
                              "or pass --hub-listen to be the hub") from None
        if guard is not None:
            try:
                guard(self.session)
            except BaseException:
                self.session.close()
                raise
        self.linger_s = linger_s
        self.warnings: list[str] = []
        self.publishers: dict[tuple[str, str], TypedPublisher] = {}
        for t in topics:
            pool = (bus.shm_pool_bytes if shm and bus.shared_memory and t.schema == FRAME_SCHEMA
                    else 0)
            try:
                self.publishers[(t.topic, t.schema)] = TypedPublisher(
                    self.session, t.topic, message_class(t.schema), shm_pool_bytes=pool)
            except zenoh.ZError as exc:
                t.skipped = f"not a valid zenoh key ({str(exc).split(' at ')[0]})"
                self.warnings.append(f"{t.topic}: {t.skipped}; topic skipped")

    def wait_for_subscribers(self, timeout_s: float, settle_s: float = 0.1,
                             stop: Callable[[], bool] = lambda: False) -> int:
        """Wait until some topic has a subscriber (or the timeout, or ``stop()``); returns how many have one."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and self.matched() == 0 and not stop():
            time.sleep(0.01)
        if self.matched():
            time.sleep(settle_s)   # declarations of the other subscribers arrive together
        return self.matched()

    def matched(self) -> int:
        return sum(p._pub.matching_status.matching for p in self.publishers.values())

    def publish(self, m: LoggedMessage) -> None:
        pub = self.publishers.get((m.topic, m.schema))
        if pub is not None:
            pub.put_bytes(m.data, m.publish_time_ns)

    def close(self) -> None:
        """Close the session; after shared-memory sends, first give receivers ``linger_s`` to read them.

        A shared-memory sample is a reference into this process's segment: a receiver that
        has not read it when the segment goes away loses it.
        """
        if any(p._shm is not None and p.sent for p in self.publishers.values()):
            time.sleep(self.linger_s)
        for p in self.publishers.values():
            try:
                p.undeclare()
            except Exception:  # noqa: BLE001 - closing must finish
                pass
        self.session.close()


# -- the command --------------------------------------------------------------------------------

@dataclass(frozen=True)
class ReplayOptions:
    """Everything `swingstrike replay` takes."""

    log: Path
    launch: Path
    hub: str | None = None
    hub_listen: bool = False
    rate: float = 1.0
    loop: bool = False
    selection: Selection = Selection()
    strict: bool = False
    quiet: bool = False
    wait_s: float = 2.0
    shm: bool = False                   # frames through shared memory (as the grabber sends them)


def _bus_config(opts: ReplayOptions) -> BusConfig:
    from swingstrike.runtime.config import LaunchError, load_launch  # noqa: PLC0415

    try:
        bus = load_launch(opts.launch).bus
    except LaunchError as exc:
        raise ReplayError(str(exc)) from None
    return replace(bus, hub=opts.hub) if opts.hub else bus


class _Progress:
    """A rich progress bar over the window's log time, updated at most 10 times a second."""

    def __init__(self, console: Console, source: ReplaySource, rate: float) -> None:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn  # noqa: PLC0415

        self.span_s = max(source.span_ns * 1e-9, 1e-9)
        self.origin = source.start_ns
        self.progress = Progress(TextColumn("[bold]replay[/] x{task.fields[rate]}"), BarColumn(),
                                 TextColumn("{task.completed:.1f}/{task.total:.1f} s log time"),
                                 TextColumn("{task.fields[n]} msgs, loop {task.fields[loop]}"),
                                 TimeElapsedColumn(), console=console, transient=False)
        self.task = self.progress.add_task("replay", total=self.span_s, n=0, loop=1,
                                           rate="max" if rate == 0 else f"{rate:g}")
        self._last = 0.0
        self._stats = ReplayStats()

    def __enter__(self) -> _Progress:
        self.progress.start()
        return self

    def __call__(self, m: LoggedMessage, stats: ReplayStats) -> None:
        self._stats = stats
        now = time.monotonic()
        if now - self._last >= 0.1:
            self._last = now
            self.progress.update(self.task, completed=(m.log_time_ns - self.origin) * 1e-9,
                                 n=stats.published, loop=stats.loops + 1)

    def __exit__(self, *exc: object) -> None:
        self.progress.update(self.task, completed=self.span_s, n=self._stats.published,
                             loop=max(self._stats.loops, 1))
        self.progress.stop()


def run_replay(opts: ReplayOptions, console: Console, err: Console) -> int:
    """`swingstrike replay`: 0 when the replay ran to its end, 130 when interrupted."""
    if not opts.rate >= 0:
        raise ReplayError(f"--rate must be >= 0 (0 = as fast as possible), got {opts.rate:g}")
    replayer = Replayer(opts.rate, loop=opts.loop)
    if opts.wait_s < 0:
        raise ReplayError(f"--wait must be >= 0, got {opts.wait_s:g}")
    bus = _bus_config(opts)
    # into a possibly running stand: never the actuator topics unless named one by one
    selection = replace(opts.selection, hold_back_actuators=True)
    source = ReplaySource(opts.log, selection, strict=opts.strict)
    for w in source.warnings:
        err.print(f"[yellow]warning:[/] {w}", highlight=False, soft_wrap=True)
    actuators = [t.topic for t in source.replayed if is_actuator_topic(t.topic)]
    guard = arm_driver_guard(actuators, bus.hub) if actuators else None
    out = BusOutput(bus, source.replayed, hub_listen=opts.hub_listen, shm=opts.shm, guard=guard)
    for w in out.warnings:
        err.print(f"[yellow]warning:[/] {w}", highlight=False, soft_wrap=True)
    topics = [t for t in source.replayed if (t.topic, t.schema) in out.publishers]
    previous = {sig: signal.signal(sig, lambda *_: replayer.stop())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        if not topics:
            raise ReplayError(f"{opts.log}: nothing to replay: every selected topic was skipped")
        end_s = (source.span_ns * 1e-9)
        if not opts.quiet:
            console.print(f"replaying {len(topics)} topics of {opts.log} "
                          f"(log time {opts.selection.start_s:.3f}..{opts.selection.start_s + end_s:.3f} s) "
                          f"{'as fast as possible' if opts.rate == 0 else f'at x{opts.rate:g}'}"
                          f"{', looping' if opts.loop else ''}, "
                          f"{'listening as the hub on' if opts.hub_listen else 'via the hub'} "
                          f"{bus.hub}", highlight=False)
            for line in source.summary():
                console.print(f"  {line}", highlight=False, markup=False, soft_wrap=True)
        elif any(t.held_back == HELD_ACTUATOR for t in source.topics):
            console.print("held back (" + HELD_ACTUATOR + "): "
                          + ", ".join(t.topic for t in source.topics
                                      if t.held_back == HELD_ACTUATOR), highlight=False,
                          markup=False, soft_wrap=True)
        try:
            matched = out.wait_for_subscribers(opts.wait_s, stop=lambda: replayer.stopping)
            if matched == 0 and not replayer.stopping:
                err.print(f"[yellow]warning:[/] no subscriber for any replayed topic after "
                          f"{opts.wait_s:g} s; replaying anyway", highlight=False)
            elif not opts.quiet:
                console.print(f"{matched} of {len(topics)} topics have subscribers",
                              highlight=False)
            if opts.quiet:
                stats = replayer.run(source, out.publish)
            else:
                with _Progress(console, source, opts.rate) as prog:
                    stats = replayer.run(source, out.publish, prog)
        except KeyboardInterrupt:
            replayer.stop()
            stats = replayer.stats
            stats.stopped = True
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        out.close()
    if stats.published == 0 and not stats.stopped:
        err.print("[yellow]warning:[/] the window holds no message of the selected topics",
                  highlight=False)
    console.print(f"replayed {stats.published} messages on {len(stats.per_topic)} topics in "
                  f"{stats.wall_s:.2f} s"
                  + (f" ({stats.loops} loops)" if opts.loop else "")
                  + (f", at worst {stats.max_late_s * 1e3:.1f} ms behind schedule"
                     if opts.rate > 0 and stats.published else "")
                  + (" [yellow](stopped early)[/]" if stats.stopped else ""), highlight=False)
    return 130 if stats.stopped else 0
