"""Node: the runtime every swingstrike process is built on.

A node owns one zenoh session opened from launch.toml's settings, pins the process to its
cores, asks for SCHED_FIFO when configured, declares a liveliness token, publishes a
heartbeat, and dispatches subscribed messages in its own main loop (zenoh callbacks only
enqueue). A malformed message or a handler that raises on bad input becomes a counted,
logged rejection, never an exception that kills the process.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

import zenoh
from google.protobuf.message import Message

from swingstrike.msgs import Heartbeat, LogLine
from swingstrike.msgs.system_pb2 import LogLevel
from swingstrike.runtime import topics
from swingstrike.runtime.bus import (MalformedMessage, TypedPublisher, decode, open_session)
from swingstrike.runtime.config import BusConfig, ProcessConfig
from swingstrike.runtime.idle_gc import IdleCollector
from swingstrike.runtime.realtime import pin_to_cores, request_fifo
from swingstrike.runtime.stats import Window

M = TypeVar("M", bound=Message)

IDLE_WAKE_S = 0.05        # the main loop wakes at least this often (s), work or not
DEADLINE_RETRY_S = 0.01   # a deadline timer whose call failed is retried this much later

LEVELS = {"debug": LogLevel.LOG_LEVEL_DEBUG, "info": LogLevel.LOG_LEVEL_INFO,
          "warning": LogLevel.LOG_LEVEL_WARNING, "error": LogLevel.LOG_LEVEL_ERROR}


def _check_period_s(period_s: Any, what: str) -> None:
    """Refuse a timer period that is not a finite number of seconds > 0 (ValueError)."""
    if (isinstance(period_s, bool) or not isinstance(period_s, (int, float))
            or not math.isfinite(period_s) or not period_s > 0.0):
        raise ValueError(f"{what} must be a finite number of seconds > 0, got {period_s!r}")


class EvaluationOnly(PermissionError):
    """A pipeline process tried to subscribe to the simulator's ground truth."""


@dataclass
class _Inbox(Generic[M]):
    key: str
    cls: type[M]
    handler: Callable[[M], Any]
    keep: str                       # "latest" (keep the newest ``depth``, count drops) or "all"
    time_of: Callable[[M], int] | None
    raw: bool
    maxlen: int = 4096
    detach: Callable[[zenoh.Sample], Any] | None = None
    depth: int = 1                  # keep="latest": how many of the newest are kept
    queue: deque = field(default_factory=deque)
    lock: threading.Lock = field(default_factory=threading.Lock)
    dropped: int = 0
    received: int = 0
    rejected: int = 0

    def push(self, sample: zenoh.Sample) -> None:
        item = (time.monotonic_ns(), sample if self.detach is None else self.detach(sample))
        with self.lock:
            self.received += 1
            if self.keep == "latest":
                if len(self.queue) >= self.depth:
                    self.queue.popleft()
                    self.dropped += 1
            elif len(self.queue) >= self.maxlen:
                self.queue.popleft()
                self.dropped += 1
            self.queue.append(item)

    def drain(self) -> list[tuple[int, zenoh.Sample]]:
        with self.lock:
            items = list(self.queue)
            self.queue.clear()
        return items


@dataclass
class _Timer:
    period_s: float                 # > 0: periodic; 0: a deadline timer (fn returns the next)
    fn: Callable[[], Any]
    next_s: float


class Node:
    """One process's connection to the stand (see module docstring).

    Use as a context manager; ``spin()`` runs until SIGINT/SIGTERM or ``stop()``.
    """

    def __init__(self, settings: ProcessConfig, bus: BusConfig, *, run_dir: str = ".",
                 run_id: str = "run", install_signal_handlers: bool = True,
                 evaluation: bool = False, alive: bool = True) -> None:
        self.name = settings.name
        self.settings = settings
        self.bus_config = bus
        self.run_dir = run_dir
        self.run_id = run_id
        self.evaluation = evaluation
        self._stop = threading.Event()
        self._signalled = False       # set by SIGINT / SIGTERM (see _on_signal)
        self._wake = threading.Event()
        self._inboxes: list[_Inbox] = []
        self._subscribers: list[zenoh.Subscriber] = []
        self._publishers: list[TypedPublisher] = []
        self._timers: list[_Timer] = []
        # the collector runs in the loop's idle time once process_main hands it over
        self.collector = IdleCollector()
        self._t_start = time.monotonic()
        self._processing_us = Window()
        self._latency_us = Window()
        self._handled = 0
        self._handled_at_last_hb = 0
        self._last_hb_s = time.monotonic()
        self._cpu_at_last_hb = self._cpu_s()
        self.errors = 0
        self.extra_rejected = 0
        self.extra_dropped = 0
        self.status = "ok"
        self._reject_logs: dict[str, int] = {}

        _check_period_s(settings.heartbeat_period_s, "heartbeat_period_s")
        self.cores, warn = pin_to_cores(settings.cores)
        self._pending_warnings = [w for w in (warn,) if w]
        self.realtime, warn = request_fifo(settings.rt_priority)
        if warn:
            self._pending_warnings.append(warn)

        self.session = open_session(bus)
        self._token: Any = None
        if alive:
            self.declare_alive()
        self._hb_pub = self.publisher(topics.HEARTBEAT.format(process=self.name), Heartbeat,
                                      count=False)
        self._log_pub = self.publisher(topics.LOG.format(process=self.name), LogLine,
                                       count=False)
        if install_signal_handlers:
            signal.signal(signal.SIGINT, self._on_signal)
            signal.signal(signal.SIGTERM, self._on_signal)
        self.every(settings.heartbeat_period_s, self.publish_heartbeat)
        for w in self._pending_warnings:
            self.log("warning", w)
        self.log("info", f"started pid {os.getpid()} on cores {self.cores}"
                         + (" with SCHED_FIFO" if self.realtime else ""))

    # -- wiring --------------------------------------------------------------------------
    def publisher(self, key: str, cls: type[M], *, shm: bool = False,
                  priority: zenoh.Priority | None = None, express: bool = False,
                  drop_when_congested: bool = False, count: bool = True) -> TypedPublisher[M]:
        """A typed publisher; ``shm`` sends large payloads through shared memory."""
        pool = self.bus_config.shm_pool_bytes if (shm and self.bus_config.shared_memory) else 0
        pub = TypedPublisher(self.session, key, cls, shm_pool_bytes=pool, priority=priority,
                             express=express, drop_when_congested=drop_when_congested)
        if count:
            self._publishers.append(pub)
        return pub

    def subscribe(self, key: str, cls: type[M], handler: Callable[[M], Any], *,
                  keep: str = "all", time_of: Callable[[M], int] | None = None,
                  raw: bool = False, maxlen: int = 4096, wake: bool = True,
                  detach: Callable[[zenoh.Sample], Any] | None = None, depth: int = 1) -> None:
        """Deliver messages on ``key`` to ``handler`` in the main loop.

        keep="latest" keeps only the newest ``depth`` unprocessed messages (1: the newest
        alone) and counts the older ones as dropped (frames: with depth 2 a field is dropped
        only when two newer ones are waiting, so a hiccup of less than a field period in the
        loop costs no field); keep="all" queues up to ``maxlen``. ``time_of(msg)`` gives the
        data time in ns, for the latency percentiles. ``raw`` hands the handler the zenoh
        sample and its receive time, ``handler(sample, received_ns)`` (the recorder),
        instead of a decoded message. ``wake=False`` queues samples (stamped on receipt
        as ever) without waking the main loop, which then handles them in batches when it
        next wakes, at the latest ``IDLE_WAKE_S`` later: for a stream where a batch delay
        costs nothing and a wake per sample costs CPU (the recorder's hundreds a second).
        ``detach(sample)`` (raw only) runs on receipt, in zenoh's thread, and what it returns
        is queued and handed to the handler instead of the sample: a copy of what the
        handler needs, so that a queued sample does not hold zenoh's buffer (a shared-memory
        publisher's pool) while it waits (the recorder, which queues every frame).
        """
        if not (isinstance(depth, int) and depth >= 1):
            raise ValueError(f"depth must be an integer >= 1, got {depth!r}")
        if detach is not None and not raw:
            raise ValueError("detach applies to raw subscriptions only")
        if topics.is_evaluation_only(key) and not self.evaluation:
            raise EvaluationOnly(f"{self.name}: {key} carries the simulator's ground truth; "
                                 "only evaluation may subscribe to it")
        if keep not in ("latest", "all"):
            raise ValueError(f"keep must be 'latest' or 'all', got {keep!r}")
        inbox: _Inbox = _Inbox(key=key, cls=cls, handler=handler, keep=keep, time_of=time_of,
                               raw=raw, maxlen=maxlen, detach=detach, depth=depth)
        self._inboxes.append(inbox)

        if wake:
            def on_sample(sample: zenoh.Sample) -> None:
                inbox.push(sample)
                self._wake.set()
        else:
            on_sample = inbox.push

        self._subscribers.append(self.session.declare_subscriber(key, on_sample))

    def every(self, period_s: float, fn: Callable[[], Any]) -> None:
        """Call ``fn`` every ``period_s`` seconds from the main loop.

        Raises ValueError unless ``period_s`` is a finite number > 0: a period of 0, a
        negative or a NaN one would make the loop spin (under SCHED_FIFO, starve its core).
        """
        _check_period_s(period_s, "timer period")
        self._timers.append(_Timer(period_s, fn, time.monotonic() + period_s))

    def at_deadlines(self, fn: Callable[[], float], first_s: float | None = None) -> None:
        """Call ``fn`` from the main loop at the monotonic time (s) it returns, then again
        at the time that call returns, and so on (``first_s``: the first call, default now).

        For work due at irregular instants (the simulated stand's field ends, arm-state and
        truth ticks): the loop sleeps until exactly the next one instead of polling. A
        ``fn`` that raises is called again ``DEADLINE_RETRY_S`` later.
        """
        self._timers.append(_Timer(0.0, fn, time.monotonic() if first_s is None else first_s))

    def declare_alive(self) -> None:
        """Declare the liveliness token ss/alive/NAME: the process is ready (the supervisor
        waits for it before starting a process that depends on this one). process_main
        declares it once setup has wired the subscriptions; a Node made with alive=True
        (the default) declares it at once."""
        if self._token is None:
            self._token = self.session.liveliness().declare_token(
                topics.ALIVE.format(process=self.name))

    def wake(self) -> None:
        """Make the main loop run now (for work signalled from another thread)."""
        self._wake.set()

    # -- logging and counters -------------------------------------------------------------
    def log(self, level: str, text: str) -> None:
        """Print ``LEVEL text`` to stderr and publish it as a LogLine."""
        now = time.monotonic_ns()
        print(f"{level.upper():7s} {text}", file=sys.stderr, flush=True)
        try:
            self._log_pub.put(LogLine(t_ns=now, process=self.name, level=LEVELS[level],
                                      text=text), now)
        except Exception:  # noqa: BLE001 - logging must never take the process down
            pass

    def reject(self, where: str, reason: str) -> None:
        """Count a rejected input and log it (first few per source, then every 100th)."""
        self.extra_rejected += 1
        self._log_rejection(where, reason)

    def _log_rejection(self, where: str, reason: str) -> None:
        n = self._reject_logs.get(where, 0) + 1
        self._reject_logs[where] = n
        if n <= 5 or n % 100 == 0:
            self.log("warning", f"rejected input on {where} (#{n}): {reason}")

    @property
    def msgs_in(self) -> int:
        return sum(i.received for i in self._inboxes)

    @property
    def msgs_out(self) -> int:
        return sum(p.sent for p in self._publishers)

    @property
    def dropped(self) -> int:
        return (sum(i.dropped for i in self._inboxes) + self.extra_dropped
                + sum(p.dropped for p in self._publishers))

    @property
    def rejected(self) -> int:
        return sum(i.rejected for i in self._inboxes) + self.extra_rejected

    def note_processing(self, processing_ns: int, data_time_ns: int | None = None) -> None:
        """Record one unit of work done outside a subscription handler (e.g. a grabber)."""
        self._handled += 1
        self._processing_us.add(processing_ns / 1e3)
        if data_time_ns is not None:
            self._latency_us.add((time.monotonic_ns() - data_time_ns) / 1e3)

    def note_latency(self, latency_us: float) -> None:
        """Record one latency sample (us) measured by the process itself (the simulated
        stand's lag behind real time); it shows in the heartbeat's latency percentiles."""
        self._latency_us.add(latency_us)

    @staticmethod
    def _cpu_s() -> float:
        t = os.times()
        return t.user + t.system

    def heartbeat(self) -> Heartbeat:
        """The current heartbeat (rates since the previous one)."""
        now = time.monotonic()
        dt = max(now - self._last_hb_s, 1e-6)
        cpu = self._cpu_s()
        hb = Heartbeat(t_ns=time.monotonic_ns(), process=self.name, pid=os.getpid(),
                       loop_rate_hz=(self._handled - self._handled_at_last_hb) / dt,
                       msgs_in=self.msgs_in, msgs_out=self.msgs_out, dropped=self.dropped,
                       rejected=self.rejected, cpu_percent=100.0 * (cpu - self._cpu_at_last_hb) / dt,
                       realtime=self.realtime, status=self.status, uptime_s=now - self._t_start)
        hb.cores.extend(self.cores)
        for target, window in ((hb.processing_us, self._processing_us),
                               (hb.latency_us, self._latency_us)):
            target.p50, target.p90, target.p99, target.max = window.percentiles()
        self._last_hb_s, self._handled_at_last_hb, self._cpu_at_last_hb = now, self._handled, cpu
        return hb

    def publish_heartbeat(self) -> None:
        hb = self.heartbeat()
        self._hb_pub.put(hb, hb.t_ns)

    # -- main loop --------------------------------------------------------------------------
    def _dispatch(self, inbox: _Inbox, sample: zenoh.Sample, received_ns: int) -> None:
        t0 = time.monotonic_ns()
        try:
            msg = sample if inbox.raw else decode(sample, inbox.cls)
        except MalformedMessage as exc:
            inbox.rejected += 1
            self._log_rejection(inbox.key, str(exc))
            return
        try:
            if inbox.raw:
                inbox.handler(sample, received_ns)
            else:
                inbox.handler(msg)
        except (ValueError, MalformedMessage) as exc:
            inbox.rejected += 1
            self._log_rejection(inbox.key, f"{type(exc).__name__}: {exc}")
            return
        except Exception as exc:  # noqa: BLE001 - a bug must be seen, not kill the stand
            self.errors += 1
            self.status = f"handler error on {inbox.key}"
            tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
            self.log("error", f"handler for {inbox.key} failed: {tb}")
            if self.errors <= 3:
                traceback.print_exc(file=sys.stderr)
            return
        t1 = time.monotonic_ns()
        self._handled += 1
        self._processing_us.add((t1 - t0) / 1e3)
        if inbox.time_of is not None and not inbox.raw:
            try:
                self._latency_us.add((t1 - inbox.time_of(msg)) / 1e3)
            except Exception:  # noqa: BLE001
                pass

    def spin_once(self, timeout_s: float = IDLE_WAKE_S) -> None:
        """Wait for messages or the next timer, then handle everything pending."""
        now = time.monotonic()
        next_timer = min((t.next_s for t in self._timers), default=now + timeout_s)
        if self.collector.active and not self._wake.is_set():
            self.collector.collect_if_due(min(timeout_s, next_timer - now))
            now = time.monotonic()
        self._wake.wait(max(0.0, min(timeout_s, next_timer - now)))
        self._wake.clear()
        for inbox in self._inboxes:
            if not inbox.queue:       # read without the lock: a sample arriving now waits a pass
                continue
            for received_ns, sample in inbox.drain():
                self._dispatch(inbox, sample, received_ns)
        now = time.monotonic()
        for t in self._timers:
            if now >= t.next_s:
                if t.period_s > 0.0:
                    t.next_s = max(t.next_s + t.period_s, now)
                else:
                    t.next_s = now + DEADLINE_RETRY_S
                try:
                    result = t.fn()
                    if t.period_s == 0.0:
                        t.next_s = float(result)
                except Exception as exc:  # noqa: BLE001
                    self.errors += 1
                    self.log("error", f"timer {getattr(t.fn, '__name__', t.fn)} failed: "
                                      f"{type(exc).__name__}: {exc}")
                    if self.errors <= 3:
                        traceback.print_exc(file=sys.stderr)

    def spin(self) -> None:
        """Run the main loop until stopped."""
        while not (self._signalled or self._stop.is_set()):
            self.spin_once()

    @property
    def stopping(self) -> bool:
        return self._signalled or self._stop.is_set()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()

    def _on_signal(self, signum: int, _frame: Any) -> None:
        # Only a plain flag: a signal handler runs in the main thread between two bytecodes,
        # possibly while that thread holds the wake Event's lock inside Event.wait, so
        # Event.set() here could deadlock it. The loop wakes at least every IDLE_WAKE_S and
        # sees the flag.
        self._signalled = True

    def close(self) -> None:
        """Undeclare everything and close the session explicitly (releases shared memory)."""
        try:
            self.log("info", "stopping")
            self.publish_heartbeat()
        except Exception:  # noqa: BLE001
            pass
        for sub in self._subscribers:
            try:
                sub.undeclare()
            except Exception:  # noqa: BLE001
                pass
        for pub in [*self._publishers, self._hb_pub, self._log_pub]:
            try:
                pub.undeclare()
            except Exception:  # noqa: BLE001
                pass
        try:
            if self._token is not None:
                self._token.undeclare()
        except Exception:  # noqa: BLE001
            pass
        self.session.close()

    def __enter__(self) -> Node:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
