"""The supervisor, runtime and recorder with real processes over real zenoh."""

from __future__ import annotations

import collections
import os
import signal
import threading
import time
from pathlib import Path

import pytest
import zenoh
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from swingstrike.msgs import Heartbeat, Probe
from swingstrike.runtime.bus import decode, encoding_of

from conftest import children_of, client, launch_file, leaked_shm, quiet_shm_segments, read_log

pytestmark = pytest.mark.integration




class Heartbeats:
    """Collects heartbeats by process name."""

    def __init__(self, session: zenoh.Session) -> None:
        self.latest: dict[str, Heartbeat] = {}
        self.lock = threading.Lock()
        self.sub = session.declare_subscriber("ss/heartbeat/*", self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        hb = decode(sample, Heartbeat)
        with self.lock:
            self.latest[hb.process] = hb

    def wait(self, name: str, pred, timeout: float = 15.0) -> Heartbeat:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                hb = self.latest.get(name)
            if hb is not None and pred(hb):
                return hb
            time.sleep(0.05)
        raise AssertionError(f"no heartbeat of {name} matching the condition: "
                             f"{self.latest.get(name)}")


def test_duration_run_records_and_ends_clean(tmp_path: Path, stand_factory) -> None:
    """A --duration run exits 0, records a decodable MCAP, leaves no processes or shm."""
    shm_before = quiet_shm_segments()
    launch, _ = launch_file(tmp_path, replace={
        "params = { rate_hz = 100, payload_bytes = 64 }":
        "params = { rate_hz = 100, payload_bytes = 100000, shm = true }"})
    stand = stand_factory(launch, duration=4)
    assert stand.wait(60) == 0, stand.output
    run_id = stand.wait_for(r"log: .*/(run-[\d-]+)\.mcap").group(1)
    leftovers = [p for p in os.listdir("/proc") if p.isdigit()
                 and run_id in open(f"/proc/{p}/cmdline", "rb").read().decode(errors="replace")]
    assert leftovers == []
    assert leaked_shm(shm_before) == set()
    path = tmp_path / "logs" / f"{run_id}.mcap"
    counts: collections.Counter = collections.Counter()
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            assert type(decoded).DESCRIPTOR.full_name == schema.name
            assert message.log_time > 0 and message.publish_time > 0
        summary = reader.get_summary()
    assert counts["ss/fake/probe"] > 150          # ~100 Hz for ~3 s
    assert counts["ss/heartbeat/consumer"] >= 2
    assert any(t.startswith("ss/log/") for t in counts)
    assert summary is not None and summary.statistics.message_count == sum(counts.values())


def test_the_duration_counts_from_when_every_process_is_up(tmp_path: Path,
                                                          stand_factory) -> None:
    """A process whose setup takes 4 s (a first start compiling its kernels) still runs
    the whole --duration, and the run ends clean (no process killed mid-setup)."""
    launch, _ = launch_file(tmp_path, replace={
        "params = { rate_hz = 100, payload_bytes = 64 }":
        "params = { rate_hz = 100, payload_bytes = 64, setup_s = 4.0 }"})
    stand = stand_factory(launch, duration=2)
    assert stand.wait(90) == 0, stand.output
    log = read_log(tmp_path / "logs")
    probes = log["ss/fake/probe"]
    ran_s = (probes[-1].log_time - probes[0].log_time) * 1e-9
    assert len(probes) > 120 and ran_s > 1.5, (len(probes), ran_s)   # ~100 Hz for ~2 s


def test_sigkill_child_restarts_within_a_second(tmp_path: Path, stand_factory) -> None:
    launch, hub = launch_file(tmp_path)
    stand = stand_factory(launch)
    stand.wait_for(r"started consumer")
    session = client(hub)
    seqs: list[int] = []
    session.declare_subscriber("ss/fake/probe", lambda s: seqs.append(decode(s, Probe).seq))
    try:
        deadline = time.monotonic() + 15
        while len(seqs) < 20 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(seqs) >= 20, "no probe traffic"
        old = [pid for pid, cmd in children_of(stand.proc.pid) if "--name publisher" in cmd]
        assert len(old) == 1
        t_kill = time.monotonic()
        os.kill(old[0], signal.SIGKILL)
        new: list[int] = []
        while not new and time.monotonic() - t_kill < 5:
            new = [pid for pid, cmd in children_of(stand.proc.pid)
                   if "--name publisher" in cmd and pid != old[0]]
            time.sleep(0.01)
        restart_s = time.monotonic() - t_kill
        assert new, stand.output
        assert restart_s < 1.0, f"restarted after {restart_s:.2f} s"
        n_before = len(seqs)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not (len(seqs) > n_before + 10
                                                    and 0 in seqs[n_before:]):
            time.sleep(0.05)
        assert 0 in seqs[n_before:], "messages did not resume from the restarted publisher"
        assert "restart 1" in stand.output
    finally:
        session.close()
    stand.stop()


def test_child_ignoring_sigterm_is_killed_after_timeout(tmp_path: Path, stand_factory) -> None:
    launch, _ = launch_file(tmp_path, replace={
        'module = "fakes.fake_consumer"':
        'module = "fakes.fake_consumer"\nstop_timeout_s = 1.0\n'
        'params = { ignore_signals = ["SIGINT", "SIGTERM"] }'})
    stand = stand_factory(launch, duration=3)
    t0 = time.monotonic()
    code = stand.wait(60)
    assert code == 1, stand.output
    assert "consumer did not stop; sending SIGKILL" in stand.output
    assert "publisher did not stop" not in stand.output
    assert time.monotonic() - t0 < 25


def test_malformed_payloads_are_rejected_and_counted(tmp_path: Path, stand_factory) -> None:
    launch, hub = launch_file(tmp_path)
    stand = stand_factory(launch)
    stand.wait_for(r"started consumer")
    session = client(hub)
    beats = Heartbeats(session)
    try:
        beats.wait("consumer", lambda hb: hb.msgs_in > 50)
        bad = [(b"\xff\xff\xff\xff\xff", encoding_of(Probe)),        # not protobuf
               (Probe(seq=1).SerializeToString(), zenoh.Encoding.TEXT_PLAIN),  # no schema
               (b"\x08\x01", zenoh.Encoding.APPLICATION_PROTOBUF.with_schema("nope.Thing"))]
        for topic in ("ss/fake/probe", "ss/heartbeat/consumer", "ss/some/other"):
            for payload, enc in bad:
                session.put(topic, payload, encoding=enc)
        hb = beats.wait("consumer", lambda hb: hb.rejected >= 3)
        later = beats.wait("consumer", lambda h: h.msgs_in > hb.msgs_in + 50)
        assert later.pid == hb.pid                       # still the same process
        beats.wait("recorder", lambda h: h.rejected >= 7)  # every bad sample it saw
        assert "rejected input on ss/fake/probe" in stand.output
        assert all(p.poll() is None for p in [stand.proc])
    finally:
        session.close()
    stand.stop()
    assert stand.proc.returncode == 0, stand.output


def test_required_child_that_keeps_crashing_stops_the_run(tmp_path: Path, stand_factory) -> None:
    launch, _ = launch_file(tmp_path, replace={
        'module = "fakes.fake_consumer"':
        'module = "fakes.fake_consumer"\nmax_restarts = 2\n'
        'params = { crash_after_s = 0.2 }'})
    stand = stand_factory(launch, duration=60)
    code = stand.wait(60)
    assert code == 1, stand.output
    assert "required process failed: consumer exited with status 3 after 2 restarts" in stand.output


def test_heartbeat_reports_rate_and_latency(tmp_path: Path, stand_factory) -> None:
    launch, hub = launch_file(tmp_path)
    stand = stand_factory(launch, duration=12)
    session = client(hub)
    beats = Heartbeats(session)
    try:
        hb = beats.wait("consumer", lambda h: h.msgs_in > 200 and h.loop_rate_hz > 0)
        assert 50 < hb.loop_rate_hz < 150                 # the publisher sends at 100 Hz
        assert 0 < hb.latency_us.p50 <= hb.latency_us.p99 <= hb.latency_us.max
        assert 0 < hb.processing_us.p50 <= hb.processing_us.p99
        assert list(hb.cores) == [1] or os.cpu_count() == 1
    finally:
        session.close()
    # the status table printed while running shows those numbers
    stand.wait_for(r"│consumer\s+│ running\s+│\s+\d+ │\s+0 │\s+\d{2,3}\.\d │\s+[1-9]\d*/\d+ │"
                   r"\s+[1-9]\d*/\d+ │",
                   timeout=30)
    assert stand.wait(60) == 0, stand.output


def test_launch_errors_are_one_line(tmp_path: Path, stand_factory) -> None:
    launch, _ = launch_file(tmp_path, extra="[process.bad]\nmodule = 'x'\nrestart = 'sometimes'\n")
    stand = stand_factory(launch, duration=1)
    assert stand.wait(30) == 2
    assert "restart must be one of never, on-failure, always" in stand.output
    assert "Traceback" not in stand.output
    missing = stand_factory(tmp_path / "nope.toml", duration=1)
    assert missing.wait(30) == 2
    assert "launch file not found" in missing.output
