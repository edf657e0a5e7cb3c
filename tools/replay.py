"""`swingstrike replay`: republish a recorded log over zenoh, byte for byte, paced on its log time.

Safety: a replay joins a stand that may be running, so by default it never publishes the
topics that move the arm or drive the experiment (``topics.ACTUATOR_TOPICS``: setpoints,
arm state, strike plans, experiment commands). They are replayed only when named one by
one in ``--topics`` (a wildcard does not name them), and even then replay refuses, before
publishing anything, while an arm driver is alive on the bus (its heartbeat, liveliness
token or arm state seen within ``replay_bus.ARM_DRIVER_PROBE_S``). ``--replace`` replays into
a private hub of its own (swingstrike.tools.replace) and is not affected.

This module paces the messages on their log time (:class:`Replayer`) and runs the command;
which topics are replayed is swingstrike.tools.replay_topics', reading them from the log
swingstrike.tools.replay_source's, publishing them swingstrike.tools.replay_bus'.
"""

from __future__ import annotations

import signal
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich.console import Console

from swingstrike.tools.replay_bus import BusOutput, ReplayError, arm_driver_guard
from swingstrike.tools.replay_source import LoggedMessage, ReplaySource, Selection
from swingstrike.tools.replay_topics import HELD_ACTUATOR, is_actuator_topic

if TYPE_CHECKING:
    from swingstrike.runtime.config import BusConfig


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
