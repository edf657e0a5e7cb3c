"""A restarted recorder continues the run's log in a new segment file and never truncates one;
the log tools read every segment of a run as one log, in log-time order."""

from __future__ import annotations

import hashlib
import io
import json
import os
import signal
import time
from pathlib import Path

import pytest
from rich.console import Console

from swingstrike.msgs import Heartbeat, Probe
from swingstrike.logs.samples import SampleRecorder
from swingstrike.logs.writer import Recorder
from swingstrike.logs.frames import iter_restored
from swingstrike.logs.info import log_info
from swingstrike.logs.merged import iter_ordered, scan_log
from swingstrike.logs.reader import scan_file
from swingstrike.logs.segments import LogError, find_segments, resolve_log, segment_path
from swingstrike.tools.logs import print_info
from swingstrike.tools.replay_source import ReplaySource, Selection, iter_log

from conftest import REPO, client, launch_file

FRAME_ENC = "application/protobuf;swingstrike.Frame"
PROBE_ENC = "application/protobuf;swingstrike.Probe"
T0 = 3_000_000_000_000     # log time of the first message, ns


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _touch(*paths: Path) -> None:
    for p in paths:
        p.write_bytes(b"")


# -- naming and finding ---------------------------------------------------------------------------

def test_segment_path_names_and_bad_input(tmp_path: Path) -> None:
    assert segment_path(tmp_path, "run-1", 0) == tmp_path / "run-1.mcap"
    assert segment_path(tmp_path, "run-1", 1) == tmp_path / "run-1.1.mcap"
    assert segment_path(tmp_path, "run-1", 12) == tmp_path / "run-1.12.mcap"
    for index in (-1, 1.0, True, "2"):
        with pytest.raises(ValueError, match="segment index must be an integer >= 0"):
            segment_path(tmp_path, "run-1", index)  # type: ignore[arg-type]
    for run_id in ("", "a/b", ".."):
        with pytest.raises(ValueError, match="run id must be a plain file name stem"):
            segment_path(tmp_path, run_id, 0)


def test_find_segments_in_index_order_and_nothing_else(tmp_path: Path) -> None:
    run = tmp_path / "run-7.mcap"
    later = {i: tmp_path / f"run-7.{i}.mcap" for i in (2, 1, 10)}
    decoys = [tmp_path / n for n in ("run-7.recovered.mcap", "run-7.01.mcap", "run-7.x.mcap",
                                     "run-7.1.mcap.tmp", "run-77.1.mcap", "run-.1.mcap",
                                     "run-7.1.recovered.mcap")]
    _touch(run, *later.values(), *decoys)
    want = [run, later[1], later[2], later[10]]          # numeric, not lexical, order
    assert find_segments(run) == want
    assert find_segments(str(run)) == want
    assert resolve_log(run) == run
    # a later segment named explicitly is read alone
    assert find_segments(later[2]) == [later[2]]
    # a log without segments, and a name that only looks like a segment
    (tmp_path / "solo").mkdir()
    solo = tmp_path / "solo" / "a.2.mcap"                 # run id "a.2": no a.mcap beside it
    _touch(solo, tmp_path / "solo" / "a.2.1.mcap")
    assert find_segments(solo) == [solo, tmp_path / "solo" / "a.2.1.mcap"]
    assert find_segments(tmp_path / "missing.mcap") == [tmp_path / "missing.mcap"]
    assert find_segments(tmp_path / "notes.txt") == [tmp_path / "notes.txt"]


def test_find_segments_of_a_run_directory(tmp_path: Path) -> None:
    d = tmp_path / "logs"
    d.mkdir()
    with pytest.raises(LogError, match="no MCAP log"):
        find_segments(d)
    _touch(d / "run-1.mcap", d / "run-1.1.mcap", d / "run-1.recovered.mcap")
    assert find_segments(d) == [d / "run-1.mcap", d / "run-1.1.mcap"]
    assert resolve_log(d) == d / "run-1.mcap"
    _touch(d / "run-2.mcap")
    with pytest.raises(LogError, match=r"holds the logs of 2 runs \(run-1.mcap, run-2.mcap\)"):
        find_segments(d)


# -- the no-truncate rule and the flush -----------------------------------------------------------

def _probe(rec: Recorder, i: int, t_ns: int, topic: str = "ss/fake/probe") -> None:
    rec.write(topic, "swingstrike.Probe", Probe(t_ns=t_ns, seq=i, payload=bytes(8)).SerializeToString(),
              t_ns + 1000, t_ns)


def test_a_restarted_recorder_never_truncates_and_takes_the_first_free_index(tmp_path: Path) -> None:
    first = Recorder.for_run(tmp_path, "run-9", metadata={"clock": "monotonic_ns"})
    assert first.path == tmp_path / "run-9.mcap" and first.segment == 0
    for i in range(50):
        _probe(first, i, T0 + i * 10_000_000)
    first.flush()
    # killed: never closed. What it wrote stays, byte for byte, through every later start.
    before = _digest(first.path)
    second = Recorder.for_run(tmp_path, "run-9", metadata={"clock": "monotonic_ns"})
    assert second.path == tmp_path / "run-9.1.mcap" and second.segment == 1
    _probe(second, 0, T0 + 2_000_000_000)
    second.close()
    third = Recorder.for_run(tmp_path, "run-9")
    assert third.path == tmp_path / "run-9.2.mcap" and third.segment == 2
    third.close()
    assert _digest(first.path) == before
    assert scan_file(first.path).message_count == 50
    # the segment index is in each file's metadata
    for path, index in ((first.path, "0"), (second.path, "1"), (third.path, "2")):
        (meta,) = [m for m in scan_file(path).metadata if m.name == "swingstrike"]
        assert meta.metadata["segment"] == index and meta.metadata["run_id"] == "run-9"
    assert dict(scan_file(second.path).metadata[0].metadata)["clock"] == "monotonic_ns"
    # a gap in the numbering is the first free index
    (tmp_path / "run-9.1.mcap").unlink()
    fourth = Recorder.for_run(tmp_path, "run-9")
    assert fourth.path == tmp_path / "run-9.1.mcap"
    fourth.close()
    # an explicit path that exists is refused and left as it was
    with pytest.raises(FileExistsError):
        Recorder(first.path)
    assert _digest(first.path) == before


def test_a_new_segment_is_a_readable_mcap_at_once(tmp_path: Path) -> None:
    """Header and metadata are on disk when the recorder starts: a segment killed before its
    first flush is an empty log, not an unreadable file."""
    rec = Recorder.for_run(tmp_path, "early")
    scan = scan_file(rec.path)                      # read while the recorder still runs
    assert scan.header is not None and scan.message_count == 0 and not scan.finalised
    assert scan.metadata[0].metadata["segment"] == "0"
    rec.close()


def test_flush_writes_the_chunk_and_fsyncs_the_file(tmp_path: Path, monkeypatch) -> None:
    synced: list[int] = []
    real_fsync = os.fsync

    def fsync(fd: int) -> None:
        synced.append(fd)
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    rec = Recorder.for_run(tmp_path, "sync", chunk_bytes=1 << 30)
    fd = rec._file.fileno()
    synced.clear()
    for i in range(30):
        _probe(rec, i, T0 + i * 10_000_000)
    assert scan_file(rec.path).message_count == 0   # in the chunk in progress, in memory
    rec.flush()
    assert synced == [fd]
    assert scan_file(rec.path).message_count == 30  # on disk, without a close
    rec.close()
    assert synced == [fd, fd] and scan_file(rec.path).finalised


# -- reading a run of several segments as one log ---------------------------------------------------

def _frame(seq: int, t_ns: int, disc_frame) -> bytes:
    return disc_frame(seq, t_ns, 64, 48).SerializeToString()


def _segmented_run(tmp_path: Path, disc_frame, cut_last: bool = False) -> tuple[Path, dict]:
    """A run whose recorder was SIGKILLed at 1.0 s (its last, unflushed chunk lost, the file
    cut inside the chunk being written) and restarted at 1.5 s, with frames (pixels stored
    once, in the images) in both segments and a topic only in the second one. Channels are
    registered in another order in the second segment, so their file ids differ."""
    run_dir = tmp_path / "logs"
    expect: dict = {"probe": [], "frames": [], "beats": []}
    rec = Recorder.for_run(run_dir, "run-x", chunk_bytes=1 << 30)
    samples = SampleRecorder(rec)
    for i in range(100):                                  # 0.0 .. 0.99 s
        t = T0 + i * 10_000_000
        samples.record("ss/fake/probe", PROBE_ENC, Probe(t_ns=t, seq=i).SerializeToString(),
                       t + 1000, t)
        if i % 4 == 0:
            payload = _frame(i // 4, t, disc_frame)
            samples.record("ss/camera/cam0/frames", FRAME_ENC, payload, t + 2000, t)
            if i < 80:
                expect["frames"].append(payload)
        if i < 80:
            expect["probe"].append(t + 1000)
        if i in (39, 79):
            rec.flush()                                   # two chunks reach the disk
    rec.flush()                                           # a third, which the kill cuts
    first = rec.path
    chunks = scan_file(first).chunks
    assert len(chunks) == 3
    rec._file.close()                                     # the process dies here
    data = first.read_bytes()
    first.write_bytes(data[:chunks[2].offset + chunks[2].length // 2])

    rec = Recorder.for_run(run_dir, "run-x", chunk_bytes=1 << 30)
    assert rec.path == run_dir / "run-x.1.mcap"
    samples = SampleRecorder(rec)
    for i in range(150, 250):                             # 1.5 .. 2.49 s
        t = T0 + i * 10_000_000
        if i % 4 == 0:
            payload = _frame(i // 4, t, disc_frame)
            samples.record("ss/camera/cam0/frames", FRAME_ENC, payload, t + 2000, t)
            expect["frames"].append(payload)
        samples.record("ss/heartbeat/recorder", "application/protobuf;swingstrike.Heartbeat",
                       Heartbeat(t_ns=t, process="recorder").SerializeToString(), t + 500, t)
        expect["beats"].append(t + 500)
        samples.record("ss/fake/probe", PROBE_ENC, Probe(t_ns=t, seq=i).SerializeToString(),
                       t + 1000, t)
        expect["probe"].append(t + 1000)
        if i % 40 == 0:
            rec.flush()
    if cut_last:
        rec.flush()
        second = rec.path
        last = scan_file(second).chunks[-1]
        rec._file.close()
        second.write_bytes(second.read_bytes()[:last.offset + 20])
        kept = {m.log_time for ch, m in iter_ordered(scan_file(second))}
        expect = {k: [t for t in v if t < T0 + 1_200_000_000 or t in kept]
                  for k, v in expect.items() if k != "frames"}
    else:
        rec.close()
    return first, expect


def test_segments_read_as_one_log_in_time_order(tmp_path: Path, tools) -> None:
    first, expect = _segmented_run(tmp_path, tools.disc_frame)
    second = first.with_name("run-x.1.mcap")
    scan = scan_log(first)
    assert [s.path for s in scan.segments] == [first, second]
    assert scan_log(first.parent).segments[1].path == second      # the run directory
    # one channel per topic across the files, every message in log-time order
    assert sorted(c.topic for c in scan.channels.values()) == [
        "ss/camera/cam0/frames", "ss/camera/cam0/image", "ss/fake/probe", "ss/heartbeat/recorder"]
    got = [(ch.topic, m.log_time) for ch, m in iter_ordered(scan)]
    assert [t for _, t in got] == sorted(t for _, t in got)
    assert [t for topic, t in got if topic == "ss/fake/probe"] == expect["probe"]
    assert [t for topic, t in got if topic == "ss/heartbeat/recorder"] == expect["beats"]
    assert scan.message_count == len(got)
    assert not scan.finalised and scan.damaged          # the first segment was cut
    assert scan.segments[0].tail is not None and scan.segments[1].finalised
    # frames get their pixels back in both segments (FrameRestorer over the merged channels)
    frame_ids = [c for c, ch in scan.channels.items() if ch.topic == "ss/camera/cam0/frames"]
    assert [m.data for _, m in iter_restored(scan, frame_ids)] == expect["frames"]
    # replay's reading half: the same messages, and it says what is missing
    source = ReplaySource(first, Selection(include_system=True))
    msgs = list(source.messages())
    assert [m.log_time_ns for m in msgs if m.topic == "ss/fake/probe"] == expect["probe"]
    assert [m.data for m in msgs if m.topic == "ss/camera/cam0/frames"] == expect["frames"]
    assert source.restorer.unrestored == 0
    assert any(w.startswith(f"{first} is not finalised") for w in source.warnings)
    assert any("is not in the log: run-x.mcap ends and run-x.1.mcap begins" in w
               for w in source.warnings), source.warnings
    assert [m.log_time_ns for m in iter_log(first.parent)] == [
        m.log_time_ns for m in iter_log(first)]
    with pytest.raises(LogError, match="--strict refuses damaged logs"):
        ReplaySource(first, strict=True)


def test_log_info_reports_each_segment_and_the_whole(tmp_path: Path, tools) -> None:
    first, expect = _segmented_run(tmp_path, tools.disc_frame)
    info = log_info(first)
    assert info["segment_count"] == 2 and info["damaged"] and not info["finalised"]
    seg0, seg1 = info["segments"]
    assert (seg0["segment"], seg1["segment"]) == ("0", "1")
    assert not seg0["finalised"] and seg0["stopped"]["reason"].startswith("truncated CHUNK")
    assert seg1["finalised"] and not seg1["damaged"]
    assert seg0["messages"] + seg1["messages"] == info["messages"]
    assert seg1["gap_before_s"] == pytest.approx(1.5 - 0.79, abs=0.001)
    counts = {t["topic"]: t["messages"] for t in info["topics"]}
    assert counts["ss/fake/probe"] == len(expect["probe"]) and len(info["topics"]) == 4
    fs = info["frames"]["ss/camera/cam0/frames"]
    assert fs["frames"] == 20 + 25 and fs["missing"] == 38 - 19 - 1 and fs["seq_resets"] == 0
    assert info["metadata"]["swingstrike"]["segment"] == "0"
    assert info["duration_s"] == pytest.approx(2.49, abs=0.001)
    out = io.StringIO()
    print_info(info, Console(file=out, width=200))
    text = out.getvalue()
    assert "2 segments" in text and "segments: 2 read (run-x.mcap, run-x.1.mcap)" in text
    assert "segment 1: run-x.1.mcap" in text and "0.710 s after the previous segment" in text
    res = tools.swingstrike("log", "info", str(first.parent))
    assert res.returncode == 1, res.stderr              # damaged (the cut first segment)
    assert "segments: 2 read" in res.stdout and "Traceback" not in res.stderr
    # one file of a log of one file reads as before
    solo = log_info(first.with_name("run-x.1.mcap"))
    assert solo["segment_count"] == 1 and solo["finalised"] and not solo["damaged"]


def test_replace_refuses_a_log_of_several_segments(tmp_path: Path, tools) -> None:
    """--replace compares with the recorded outputs of one file: a clear error, before any bus."""
    first, _ = _segmented_run(tmp_path, tools.disc_frame)
    res = tools.swingstrike("replay", str(first), "--replace", "estimator")
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "--replace needs a log of one file; this one has 2 segments" in lines[0]
    res = tools.swingstrike("replay", str(tmp_path / "nowhere"), "--quiet")
    assert res.returncode == 2 and "nowhere: no such file" in res.stderr, res.stderr


def test_a_damaged_last_segment_is_read_up_to_the_damage(tmp_path: Path, tools) -> None:
    first, expect = _segmented_run(tmp_path, tools.disc_frame, cut_last=True)
    scan = scan_log(first)
    assert len(scan.segments) == 2 and scan.segments[1].tail is not None
    got = [(ch.topic, m.log_time) for ch, m in iter_ordered(scan)]
    assert [t for topic, t in got if topic == "ss/fake/probe"] == expect["probe"]
    assert [t for topic, t in got if topic == "ss/heartbeat/recorder"] == expect["beats"]
    assert len(expect["probe"]) > 80 + 40                 # the second segment's good chunks
    info = log_info(first)
    assert info["stopped"]["reason"].startswith("truncated")   # where the log ends


def test_an_empty_segment_is_reported_and_the_rest_read(tmp_path: Path, tools) -> None:
    first, expect = _segmented_run(tmp_path, tools.disc_frame)
    first.with_name("run-x.2.mcap").write_bytes(b"")   # killed before its header
    scan = scan_log(first)
    assert len(scan.segments) == 2 and len(scan.unreadable) == 1
    assert "run-x.2.mcap: empty file" in scan.unreadable[0] and scan.damaged
    assert [m.log_time for ch, m in iter_ordered(scan) if ch.topic == "ss/fake/probe"] == expect["probe"]
    info = log_info(first)
    assert info["unreadable_segments"] == scan.unreadable
    # a log none of whose files is MCAP is still an error
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "r.mcap").write_bytes(b"")
    (tmp_path / "bad" / "r.1.mcap").write_bytes(b"nope")
    with pytest.raises(LogError, match="r.mcap: empty file"):
        scan_log(tmp_path / "bad" / "r.mcap")


# -- the real thing: SIGKILL the recorder of a running stand ----------------------------------------

@pytest.mark.integration
def test_sigkilled_recorder_restarts_into_a_second_segment(tmp_path: Path, stand_factory,
                                                           tools) -> None:
    """The supervisor restarts a SIGKILLed recorder; the run's log, read back, covers the whole
    run in two segments: at most one flush period lost at the kill, then the restart."""
    launch, hub = launch_file(tmp_path, template=REPO / "launch.toml")
    stand = stand_factory(launch, duration=14, args=("--only", "recorder", "sim_stand"))
    stand.wait_for(r"started sim_stand")
    session = client(hub)
    beats: list[Heartbeat] = []
    states: list[int] = []           # receive times of the arm driver's 100 Hz state, ns
    session.declare_subscriber("ss/heartbeat/recorder", lambda s: beats.append(
        Heartbeat.FromString(s.payload.to_bytes())))
    session.declare_subscriber("ss/arm/state", lambda s: states.append(time.monotonic_ns()))
    try:
        deadline = time.monotonic() + 20
        while not (beats and len(states) > 200) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert beats and states, stand.output
        time.sleep(2.0)
        old_pid = beats[-1].pid
        t_kill_ns = time.monotonic_ns()
        os.kill(old_pid, signal.SIGKILL)
        deadline = time.monotonic() + 15
        while not any(b.pid != old_pid for b in beats) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert any(b.pid != old_pid for b in beats), stand.output
    finally:
        time.sleep(0.5)
        session.close()
    assert stand.wait(60) == 0, stand.output
    assert "recorder killed by SIGKILL; restarting" in stand.output
    run_id = stand.wait_for(r"log: .*/(run-[\d-]+)\.mcap").group(1)
    first = tmp_path / "logs" / f"{run_id}.mcap"
    segments = find_segments(first)
    assert [p.name for p in segments] == [first.name, first.name[:-5] + ".1.mcap"]

    res = tools.swingstrike("log", "info", str(first), "--json")
    info = json.loads(res.stdout)
    assert info["segment_count"] == 2, res.stdout + res.stderr
    seg0, seg1 = info["segments"]
    assert not seg0["finalised"] and seg1["finalised"] and seg0["messages"] > 100
    text = tools.swingstrike("log", "info", str(first))
    assert "segments: 2 read" in text.stdout, text.stdout + text.stderr

    times = [m.log_time for ch, m in iter_ordered(scan_log(first)) if ch.topic == "ss/arm/state"]
    before = [t for t in times if t < t_kill_ns]
    after = [t for t in times if t >= t_kill_ns]
    assert before and after
    lost_at_kill_s = (t_kill_ns - before[-1]) * 1e-9    # what the killed recorder never wrote
    seam_gap_s = (after[0] - before[-1]) * 1e-9          # ... plus its restart
    gaps = sorted(((b - a) * 1e-9, a) for a, b in zip(times, times[1:]))
    print(f"lost at the kill {lost_at_kill_s:.3f} s, seam gap {seam_gap_s:.3f} s, "
          f"second largest gap {gaps[-2][0]:.3f} s")
    assert lost_at_kill_s < 1.0, lost_at_kill_s          # one flush period (0.5 s) and slack
    assert gaps[-1][0] == pytest.approx(seam_gap_s)      # the only gap is at the kill
    assert gaps[-2][0] < 0.3
    assert seam_gap_s < 3.0, seam_gap_s                  # the restart: backoff and imports
    # the whole run: every arm state the bus carried while this test listened, but for the
    # seam, is in the log (the recorder started before the arm driver and outlived the test)
    assert times[0] <= states[0] + 100_000_000 and times[-1] >= states[-1]
    outside = lambda ts: [t for t in ts if states[0] <= t <= states[-1]  # noqa: E731
                          and not before[-1] < t < after[0]]
    assert len(outside(times)) >= 0.97 * len(outside(states)), (len(outside(times)),
                                                                len(outside(states)))
