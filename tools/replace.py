"""``swingstrike replay LOG --replace PROC...``: re-run live processes on recorded inputs.

The recorded inputs (frames, and the recorded outputs of every process that is not
replaced) are replayed over a private zenoh hub into freshly started copies of the replaced
processes (tracker, estimator, planner), whose new outputs a recorder captures; then the
new outputs are compared message by message with the recorded ones, matched by their data
time (publish_time). Fields that hold wall-clock measurements (processing time, when a
message was produced) are not compared; everything else must agree within ``tolerance``.
Replayed outputs later than the recording's last output of their topic are reported as
"after the end" and are not differences: the live run stopped (its recorder among the
first) before it could record the outputs of its very last inputs.
"""

from __future__ import annotations

import math
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zenoh
from google.protobuf.message import Message
from rich.console import Console

from swingstrike.msgs import Frame, Heartbeat, message_class
from swingstrike.runtime import topics
from swingstrike.runtime.bus import encoding_of
from swingstrike.runtime.config import BusConfig
from swingstrike.tools.replay import Replayer
from swingstrike.tools.replay_bus import BusOutput, ReplayError
from swingstrike.tools.replay_source import ReplaySource, Selection

# What each replaceable process publishes (its outputs are compared, not replayed).
PRODUCES: dict[str, tuple[str, ...]] = {
    "tracker": (topics.OBSERVATIONS, "ss/camera/*/annotations"),
    "estimator": (topics.MOTION,),
    "planner": (topics.PLAN,),
}
# Wall-clock fields: measurements of this run, not results.
WALL_CLOCK = {"processed_ns", "compute_us", "planning_us"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _flatten(msg: Message, prefix: str = "") -> dict[str, Any]:
    """Field path -> scalar (or bytes) for every set field, repeated fields indexed."""
    out: dict[str, Any] = {}
    for fd, value in msg.ListFields():
        name = f"{prefix}{fd.name}"
        if fd.name in WALL_CLOCK:
            continue
        if fd.is_repeated if hasattr(fd, "is_repeated") else fd.label == fd.LABEL_REPEATED:
            for i, v in enumerate(value):
                if isinstance(v, Message):
                    out.update(_flatten(v, f"{name}[{i}]."))
                else:
                    out[f"{name}[{i}]"] = v
        elif isinstance(value, Message):
            out.update(_flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def compare_messages(a: Message, b: Message, tolerance: float) -> list[str]:
    """Differences between two messages of one type ('' list = the same within tolerance)."""
    fa, fb = _flatten(a), _flatten(b)
    diffs = []
    for key in sorted(set(fa) | set(fb)):
        va, vb = fa.get(key), fb.get(key)
        if isinstance(va, float) or isinstance(vb, float):
            x, y = float(va or 0.0), float(vb or 0.0)
            if not (x == y or (math.isfinite(x) and math.isfinite(y)
                               and abs(x - y) <= tolerance * max(1.0, abs(x), abs(y)))):
                diffs.append(f"{key}: {x!r} -> {y!r}")
        elif va != vb:
            diffs.append(f"{key}: {va!r} -> {vb!r}")
    return diffs


@dataclass
class TopicComparison:
    """How one output topic of the replaced processes compares with the recording."""

    topic: str
    recorded: int = 0
    replayed: int = 0
    identical: int = 0
    within_tolerance: int = 0
    different: int = 0
    missing: int = 0
    extra: int = 0
    after_end: int = 0       # replayed outputs later than the recording's last one
    examples: list[str] = field(default_factory=list)

    @property
    def reproduced(self) -> bool:
        return self.different == 0 and self.missing == 0 and self.extra == 0


def _read(path: Path, patterns: list[re.Pattern[str]]) -> dict[str, list[tuple[int, str, bytes]]]:
    from mcap.reader import make_reader

    out: dict[str, list[tuple[int, str, bytes]]] = {}
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if any(p.fullmatch(channel.topic) for p in patterns):
                out.setdefault(channel.topic, []).append(
                    (message.publish_time, schema.name, message.data))
    return out


def compare_logs(recorded: Path, replayed: Path, outputs: list[str], tolerance: float,
                 t_from_ns: int = 0) -> list[TopicComparison]:
    """Match each output message by data time and compare (see module docstring)."""
    from swingstrike.tools.replay_topics import pattern_regex

    pats = [pattern_regex(p) for p in outputs]
    old, new = _read(recorded, pats), _read(replayed, pats)
    result = []
    for topic in sorted(set(old) | set(new)):
        cmp = TopicComparison(topic)
        a = [m for m in old.get(topic, []) if m[0] >= t_from_ns]
        b = [m for m in new.get(topic, []) if m[0] >= t_from_ns]
        cmp.recorded, cmp.replayed = len(a), len(b)
        by_time: dict[int, list[tuple[int, str, bytes]]] = {}
        for m in b:
            by_time.setdefault(m[0], []).append(m)
        for t, schema, data in a:
            cands = by_time.get(t)
            if not cands:
                cmp.missing += 1
                continue
            _, schema_b, data_b = cands.pop(0)
            if data == data_b:
                cmp.identical += 1
                continue
            cls = message_class(schema)
            diffs = compare_messages(cls.FromString(data), cls.FromString(data_b), tolerance)
            if diffs:
                cmp.different += 1
                if len(cmp.examples) < 3:
                    cmp.examples.append(f"t={t / 1e9:.3f}: " + "; ".join(diffs[:3]))
            else:
                cmp.within_tolerance += 1
        last_recorded = a[-1][0] if a else -1
        left = [t for t, v in by_time.items() for _ in v]
        # outputs for inputs at the very end: the live run stopped (its recorder first)
        # before it could record them, so they are not differences
        cmp.after_end = sum(1 for t in left if t > last_recorded)
        cmp.extra = len(left) - cmp.after_end
        result.append(cmp)
    return result


def _background_from_log(source: ReplaySource) -> dict[str, Frame]:
    """Per camera: the median of the fields the grabber flagged as background capture."""
    stacks: dict[str, list[np.ndarray]] = {}
    for m in source.messages():
        if m.schema != Frame.DESCRIPTOR.full_name:
            continue
        f = Frame.FromString(m.data)
        if not f.header.background:
            if stacks:
                break
            continue
        h = f.header
        stacks.setdefault(h.camera, []).append(
            np.frombuffer(f.data, np.uint8).reshape(h.height, h.width))
    out = {}
    for cam, imgs in stacks.items():
        bg = np.median(np.stack(imgs), axis=0).astype(np.uint8)
        h, w = bg.shape
        out[cam] = Frame(encoding="mono8", data=bg.tobytes())
        out[cam].header.camera, out[cam].header.width, out[cam].header.height = cam, w, h
        out[cam].header.background = True
    return out


def _replace_launch(launch: Path, port: int, out: Path) -> Path:
    """The launch file on a private hub port (the replaced processes run with --only)."""
    text = re.sub(r'hub = "tcp/127\.0\.0\.1:\d+"', f'hub = "tcp/127.0.0.1:{port}"',
                  launch.read_text())
    path = out / "replace-launch.toml"
    path.write_text(text)
    return path


def run_replace(log: Path, procs: list[str], launch: Path, rate: float, tolerance: float,
                console: Console, keep_dir: Path | None = None) -> int:
    """Replay ``log`` into fresh ``procs`` and compare; 0 when every output is reproduced."""
    unknown = [p for p in procs if p not in PRODUCES]
    if unknown:
        raise ReplayError(f"cannot replace {', '.join(unknown)}: replaceable processes are "
                          f"{', '.join(PRODUCES)}")
    outputs = [t for p in procs for t in PRODUCES[p]]
    probe = ReplaySource(log, Selection())
    present = {t.topic for t in probe.replayed}
    from swingstrike.tools.replay_topics import topic_matches
    exclude = tuple(p for p in (*outputs, "ss/sim/**", "ss/arm/setpoint", "ss/sequencer/**")
                    if any(topic_matches(p, t) for t in present))
    source = ReplaySource(log, Selection(exclude=exclude), scan=probe.scan)
    for w in source.warnings:
        console.print(f"[yellow]warning:[/] {w}")
    backgrounds = _background_from_log(source)
    port = _free_port()
    tmp = Path(keep_dir) if keep_dir else Path(tempfile.mkdtemp(prefix="swingstrike-replace-"))
    tmp.mkdir(parents=True, exist_ok=True)
    launch_file = _replace_launch(launch, port, tmp)
    sup = subprocess.Popen([sys.executable, "-m", "swingstrike", "run", "--launch", str(launch_file),
                            "--log-dir", str(tmp), "--no-live", "--only", "recorder", *procs,
                            "--set", 'tracker.frames="all"',
                            "--set", 'planner.clock="data"'],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    try:
        deadline = time.monotonic() + 30
        ready = set()
        bus = BusConfig(hub=f"tcp/127.0.0.1:{port}")
        while True:                # the supervisor's hub comes up after its imports
            try:
                out = BusOutput(bus, source.replayed)
                break
            except ReplayError:
                if time.monotonic() > deadline or sup.poll() is not None:
                    raise
                time.sleep(0.3)
        qs = [out.session.declare_queryable(
            topics.BACKGROUND.format(camera=cam),
            lambda q, f=frame: q.reply(q.key_expr, f.SerializeToString(), encoding=encoding_of(Frame)))
            for cam, frame in backgrounds.items()]
        alive = out.session.liveliness().declare_subscriber(
            topics.ALIVE.format(process="*"),
            lambda s: ready.add(str(s.key_expr).rsplit("/", 1)[-1]), history=True)
        status: dict[str, str] = {}
        hb = out.session.declare_subscriber(
            topics.HEARTBEAT.format(process="*"),
            lambda s: status.__setitem__(*(lambda h: (h.process, h.status))(
                Heartbeat.FromString(s.payload.to_bytes()))))
        # every replaced process up, and the tracker holding its background
        while time.monotonic() < deadline and not (
                set(procs) <= ready and all(p in status and not status[p].startswith("waiting")
                                            for p in procs)):
            time.sleep(0.05)
        hb.undeclare()
        if not set(procs) <= ready:
            raise ReplayError(f"replaced processes did not start: {sorted(set(procs) - ready)}")
        # the direct links to the replaced processes are up when every input they
        # subscribe to has a matching subscriber (zenoh would otherwise drop the first samples)
        inputs = [pub for (topic, _), pub in out.publishers.items()
                  if topic.endswith("/frames") or topic in (topics.OBSERVATIONS, topics.MOTION)]
        while time.monotonic() < deadline and not all(
                p._pub.matching_status.matching for p in inputs):
            time.sleep(0.05)
        time.sleep(0.5)
        console.print(f"replaying {log} into fresh {', '.join(procs)} at x{rate:g} ...")
        stats = Replayer(rate).run(source, out.publish)
        time.sleep(1.0)            # the last outputs reach the recorder
        alive.undeclare()
        for q in qs:
            q.undeclare()
        out.close()
    finally:
        if sup.poll() is None:
            sup.send_signal(signal.SIGINT)
        try:
            out_text, _ = sup.communicate(timeout=30)
            lines = out_text.splitlines()
        except subprocess.TimeoutExpired:
            sup.kill()
            sup.wait()
    new_logs = sorted(tmp.glob("run-*.mcap"))
    if not new_logs:
        raise ReplayError("the replaced processes' run left no log:\n" + "\n".join(lines[-15:]))
    console.print(f"replayed {stats.published} messages; new outputs in {new_logs[-1]}")
    first_input = source.start_ns
    result = compare_logs(log, new_logs[-1], outputs, tolerance, t_from_ns=first_input)
    ok = True
    for c in result:
        status = "[green]reproduced[/]" if c.reproduced else "[bold red]differs[/]"
        console.print(f"{c.topic}: {status}: recorded {c.recorded}, replayed {c.replayed}, "
                      f"identical {c.identical}, within {tolerance:g} {c.within_tolerance}, "
                      f"different {c.different}, missing {c.missing}, extra {c.extra}"
                      + (f" (and {c.after_end} after the recording's end)" if c.after_end else ""))
        for ex in c.examples:
            console.print(f"    {ex}", highlight=False)
        ok &= c.reproduced
    return 0 if ok else 1
