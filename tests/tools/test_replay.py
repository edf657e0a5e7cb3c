"""`swingstrike replay` over real zenoh: byte-identical delivery, filters, time window, pacing, bad input."""

from __future__ import annotations

import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from google.protobuf import descriptor_pb2
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from mcap.writer import CompressionType, Writer

from swingstrike.msgs import Probe, file_descriptor_set
from swingstrike.logs.merged import iter_ordered, scan_log
from swingstrike.tools.replay import Replayer
from swingstrike.tools.replay_source import LoggedMessage, Selection, iter_log
from swingstrike.tools.replay_topics import is_system_topic

from conftest import REPO, free_port, launch_file

pytestmark = pytest.mark.integration

SYSTEM = ("ss/heartbeat/", "ss/log/", "ss/alive/")


def _expected(stock: list, keep) -> dict[str, list[tuple[str, bytes, bytes]]]:
    out: dict[str, list[tuple[str, bytes, bytes]]] = {}
    for topic, schema, data, _lt, pt in stock:
        if keep(topic):
            out.setdefault(topic, []).append((f"application/protobuf;{schema}", data,
                                              struct.pack("<q", pt)))
    return out


def _got(received) -> dict[str, list[tuple[str, bytes, bytes]]]:
    return {t: [(enc, data, att) for enc, data, att, _ in items]
            for t, items in received.by_topic().items()}


def test_rate0_replays_every_selected_message_byte_identical(stand_log: Path, hub, tools) -> None:
    """Every non-system message arrives once, in order per topic, same bytes, encoding and data time."""
    launch, received = hub
    res = tools.swingstrike("replay", str(stand_log), "--launch", str(launch), "--rate", "0",
                            "--quiet")
    assert res.returncode == 0, res.stdout + res.stderr
    expected = _expected(tools.stock_messages(stand_log), lambda t: not t.startswith(SYSTEM))
    n = sum(map(len, expected.values()))
    assert n > 100 and set(expected) == {"ss/fake/probe"}
    assert received.wait_count(n) == n
    assert _got(received) == expected
    assert f"replayed {n} messages on 1 topics" in res.stdout
    assert res.stderr == ""


def test_topics_exclude_and_system_topics(stand_log: Path, hub, tools) -> None:
    """--topics/--exclude select by glob or **; system topics only when named or --include-system."""
    launch, received = hub
    stock = tools.stock_messages(stand_log)
    res = tools.swingstrike("replay", str(stand_log), "--launch", str(launch), "--rate", "0",
                            "--quiet", "--topics", "ss/log/recorder", "ss/heartbeat/*",
                            "ss/fake/probe", "--exclude", "ss/fake/*")
    assert res.returncode == 0, res.stderr
    expected = _expected(stock, lambda t: t == "ss/log/recorder")
    n = sum(map(len, expected.values()))
    assert received.wait_count(n) == n and _got(received) == expected

    received.clear()
    res = tools.swingstrike("replay", str(stand_log), "--launch", str(launch), "--rate", "0",
                            "--quiet", "--include-system", "--topics", "ss/heartbeat/**",
                            "--exclude", "ss/heartbeat/consumer")
    assert res.returncode == 0, res.stderr
    expected = _expected(stock, lambda t: t.startswith("ss/heartbeat/")
                         and t != "ss/heartbeat/consumer")
    assert {"ss/heartbeat/recorder", "ss/heartbeat/publisher"} <= set(expected)
    n = sum(map(len, expected.values()))
    assert received.wait_count(n) == n and _got(received) == expected


def test_window_and_pacing(stand_log: Path, hub, tools) -> None:
    """--start/--duration pick exactly that log-time range; --rate 1 keeps its timing, --rate 0 does not wait."""
    launch, received = hub
    stock = tools.stock_messages(stand_log)
    t0 = min(m[3] for m in stock)
    lo, hi = t0 + 500_000_000, t0 + 2_000_000_000
    window = [m for m in stock if m[0] == "ss/fake/probe" and lo <= m[3] < hi]
    log_time = {m[2]: m[3] for m in window}
    args = ("replay", str(stand_log), "--launch", str(launch), "--quiet", "--start", "0.5",
            "--duration", "1.5", "--topics", "ss/fake/probe")
    spans = {}
    for rate in ("1", "0"):
        received.clear()
        t_start = time.monotonic()
        res = tools.swingstrike(*args, "--rate", rate)
        wall = time.monotonic() - t_start
        assert res.returncode == 0, res.stderr
        assert received.wait_count(len(window)) == len(window)
        items = received.by_topic()["ss/fake/probe"]
        assert [data for _, data, _, _ in items] == [m[2] for m in window]
        arrivals = [(t, log_time[data]) for _, data, _, t in items]
        spans[rate] = (arrivals[-1][0] - arrivals[0][0]) * 1e-9
        if rate == "1":
            log_span = (arrivals[-1][1] - arrivals[0][1]) * 1e-9   # what the window holds
            assert log_span > 0.8
            assert abs(spans[rate] - log_span) < 0.3, (spans[rate], log_span)
            errors = sorted(abs((t - arrivals[0][0]) - (lt - arrivals[0][1])) * 1e-9
                            for t, lt in arrivals)
            assert errors[int(0.95 * len(errors))] < 0.2
            assert wall > log_span
    assert spans["0"] < 0.3 * spans["1"], spans


def _error(res: subprocess.CompletedProcess, *needles: str) -> None:
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert "Traceback" not in res.stdout + res.stderr


def test_bad_inputs_are_one_line_errors(stand_log: Path, tmp_path: Path, tools, hub) -> None:
    """Missing or non-MCAP file, unknown topic, no hub, hub port taken, bad numbers: one line, exit 2."""
    taken_launch, _ = hub                          # a session already listens on this one
    (tmp_path / "free").mkdir()
    launch, endpoint = launch_file(tmp_path / "free")   # nobody listens on this hub
    run = lambda *a: tools.swingstrike("replay", *a, "--launch", str(launch), "--quiet")  # noqa: E731
    _error(run(str(stand_log), "--topics", "ss/nope", "ss/cam*/**"),
           "no topic matches ss/nope, ss/cam*/**", "the log has:", "ss/fake/probe",
           "ss/heartbeat/recorder")
    _error(run(str(tmp_path / "missing.mcap")), "missing.mcap: no such file")
    (tmp_path / "notes.mcap").write_text("not a log")
    _error(run(str(tmp_path / "notes.mcap")), "not an MCAP file")
    _error(run(str(stand_log), "--rate", "-1"), "--rate must be >= 0")
    _error(run(str(stand_log), "--start", "100"), "--start 100 s is past the end")
    _error(run(str(stand_log), "--duration", "0"), "--duration must be positive")
    _error(run(str(stand_log), "--topics", "ss/log/*"), "nothing to replay",
           "left out by default: ss/log/", "(--include-system)")
    _error(run(str(stand_log)), f"no hub listening on {endpoint}", "--hub-listen")
    _error(tools.swingstrike("replay", str(stand_log), "--launch", str(taken_launch),
                             "--hub-listen", "--quiet"), "cannot listen on", "Address already in use")
    res = tools.swingstrike("replay", str(stand_log), "--launch", str(tmp_path / "nope.toml"))
    _error(res, "launch file not found")


def _legacy_probe_fds() -> bytes:
    """swingstrike.Probe as an older build had it: one more field."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(file_descriptor_set("swingstrike.Probe"))
    for f in fds.file:
        for m in f.message_type:
            if m.name == "Probe":
                m.field.add(name="legacy_gain", number=9,
                            type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
                            label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL)
    return fds.SerializeToString()


def _widget_fds() -> bytes:
    fds = descriptor_pb2.FileDescriptorSet()
    f = fds.file.add(name="acme/widget.proto", package="acme", syntax="proto3")
    f.message_type.add(name="Widget").field.add(
        name="x", number=1, type=descriptor_pb2.FieldDescriptorProto.TYPE_INT32,
        label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL)
    return fds.SerializeToString()


def _odd_log(path: Path, disc_frame) -> None:
    """Frames (big: shared memory) and the recorder's images of them, probes with an older Probe
    schema, a topic of unknown schema."""
    with path.open("wb") as fh:
        w = Writer(fh, chunk_size=1 << 30, compression=CompressionType.ZSTD)
        w.start(library="test")
        probe = w.register_channel("ss/fake/probe", "protobuf",
                                   w.register_schema("swingstrike.Probe", "protobuf",
                                                     _legacy_probe_fds()))
        frames = w.register_channel("ss/camera/cam0/frames", "protobuf",
                                    w.register_schema("swingstrike.Frame", "protobuf",
                                                      file_descriptor_set("swingstrike.Frame")))
        widget = w.register_channel("ss/acme/widget", "protobuf",
                                    w.register_schema("acme.Widget", "protobuf", _widget_fds()))
        image = w.register_channel("ss/camera/cam0/image", "protobuf",
                                   w.register_schema("foxglove.RawImage", "protobuf",
                                                     file_descriptor_set("foxglove.RawImage")))
        t0 = 5_000_000_000
        for i in range(100):
            t = t0 + i * 20_000_000
            w.add_message(probe, t, Probe(t_ns=t, seq=i).SerializeToString(), t - 1000)
            w.add_message(widget, t, b"\x08\x07", t)
            if i % 2 == 0:
                frame = disc_frame(i // 2, t, 350, 270)
                w.add_message(frames, t + 1, frame.SerializeToString(), t)
                w.add_message(image, t + 1, RawImage(width=350, height=270, encoding="mono8",
                                                     step=350, data=frame.data).SerializeToString(), t)
            if i % 10 == 9:
                w.flush()
        w.finish()


def test_truncated_log_unknown_and_older_schemas_over_hub_listen(tmp_path: Path, joiner,
                                                                 tools) -> None:
    """A cut log is replayed up to its last complete chunk after a warning; unknown schema skipped by name,
    older schema named and replayed; the tool listens as the hub itself; frames through shared
    memory all arrive (the last ones too); --strict refuses."""
    whole = tmp_path / "odd.mcap"
    _odd_log(whole, tools.disc_frame)
    chunks = scan_log(whole).chunks
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole.read_bytes()[:chunks[6].offset + chunks[6].length // 2])
    scan = scan_log(cut)
    expected: dict[str, list[tuple[str, bytes, bytes]]] = {}
    for ch, msg in iter_ordered(scan):
        if ch.topic not in ("ss/acme/widget", "ss/camera/cam0/image"):
            expected.setdefault(ch.topic, []).append(
                (f"application/protobuf;{scan.schema_of(ch).name}", msg.data,
                 struct.pack("<q", msg.publish_time)))
    assert len(expected["ss/camera/cam0/frames"]) == 30 and len(expected["ss/fake/probe"]) == 60

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    launch, _ = launch_file(tmp_path)
    proc = subprocess.Popen([sys.executable, "-m", "swingstrike", "replay", str(cut), "--launch",
                             str(launch), "--hub", endpoint, "--hub-listen", "--rate", "0",
                             "--wait", "20", "--quiet", "--shm"], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(0.3)
        received = joiner(endpoint)
        out, err = proc.communicate(timeout=40)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out + err
    assert "cut.mcap is not finalised (truncated CHUNK record" in err
    assert "only its 6 complete chunks" in err
    assert "ss/acme/widget: unknown schema 'acme.Widget'" in err and "topic skipped" in err
    assert ("ss/fake/probe: schema swingstrike.Probe recorded with an older or different "
            "definition (differs in swingstrike/msgs/system.proto)") in err, err
    assert "Traceback" not in err
    n = sum(map(len, expected.values()))
    assert received.wait_count(n) == n
    assert _got(received) == expected

    res = tools.swingstrike("replay", str(cut), "--launch", str(launch), "--strict", "--quiet")
    _error(res, "is not finalised", "--strict refuses damaged logs")
    images = [m for m in iter_log(cut, Selection(include_derived=True))
              if m.topic == "ss/camera/cam0/image"]
    assert len(images) == 30 and images[0].schema == "foxglove.RawImage"
    named = {m.topic for m in iter_log(cut, Selection(topics=("ss/camera/cam0/image",)))}
    assert named == {"ss/camera/cam0/image"}


class _FakeClock:
    def __init__(self) -> None:
        self.now = 0
        self.sleeps: list[float] = []

    def clock(self) -> int:
        return self.now

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.now += int(s * 1e9)


def _msgs(times_s: list[float]) -> list[LoggedMessage]:
    return [LoggedMessage("ss/x", "swingstrike.Probe", b"", int(t * 1e9), 0) for t in times_s]


@pytest.mark.parametrize("rate", [1.0, 2.0, 0.5])
def test_replayer_paces_on_log_time(rate: float) -> None:
    fake = _FakeClock()
    r = Replayer(rate, clock=fake.clock, sleep=fake.sleep)
    times = [10.0, 10.25, 10.5, 12.0, 12.0]
    seen = [(fake.now, m.log_time_ns) for m in r.paced(_msgs(times), origin_ns=int(9.5e9))]
    assert [lt for _, lt in seen] == [int(t * 1e9) for t in times]
    for wall, lt in seen:
        assert wall == pytest.approx((lt - 9.5e9) / rate, abs=2)
    assert max(fake.sleeps) <= 0.1 + 1e-9          # sleeps in slices: stop() stays prompt


def test_replayer_rate0_never_sleeps_and_stop_ends_a_loop() -> None:
    fake = _FakeClock()
    r = Replayer(0, clock=fake.clock, sleep=fake.sleep)
    assert len(list(r.paced(_msgs([0, 1, 100]), 0))) == 3 and fake.sleeps == []

    class Source:
        start_ns = 0

        def messages(self):
            return iter(_msgs([0.0, 0.1, 0.2]))

    looper = Replayer(0, loop=True)
    sent: list[LoggedMessage] = []

    def publish(m: LoggedMessage) -> None:
        sent.append(m)
        if len(sent) == 7:
            looper.stop()

    stats = looper.run(Source(), publish)  # type: ignore[arg-type]
    assert len(sent) == 7 and stats.loops == 2 and stats.stopped
    assert stats.per_topic == {"ss/x": 7}
    with pytest.raises(ValueError):
        Replayer(-1)


def test_iter_log_selects_topics_and_window_in_log_time_order(stand_log: Path, tools) -> None:
    """The reading half, reusable by a later --replace mode: filters and window, in log-time order."""
    stock = tools.stock_messages(stand_log)
    t0 = min(m[3] for m in stock)
    lo, hi = t0 + 1_000_000_000, t0 + 1_700_000_000
    got = list(iter_log(stand_log, Selection(topics=("ss/**",), exclude=("ss/log/*",),
                                             start_s=1.0, duration_s=0.7)))
    want = [m for m in stock if lo <= m[3] < hi and not is_system_topic(m[0])]
    assert [tuple(g) for g in got] == want and len(got) > 30
    assert all(a.log_time_ns <= b.log_time_ns for a, b in zip(got, got[1:]))
    with_system = list(iter_log(stand_log, Selection(include_system=True)))
    assert len(with_system) == len(stock)
