"""`swingstrike log info` and `log recover` on real recordings, killed recorders and damaged files."""

from __future__ import annotations

import collections
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from google.protobuf.json_format import MessageToDict
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from swingstrike.msgs import Frame, Probe
from swingstrike.runtime.bus import TypedPublisher, open_session
from swingstrike.runtime.config import load_launch
from swingstrike.logs.info import log_info
from swingstrike.logs.merged import iter_decoded, scan_log
from swingstrike.logs.recovery import recover
from swingstrike.logs.segments import LogError

from conftest import REPO, launch_file

pytestmark = pytest.mark.integration


def decode_all_stock(path: Path) -> tuple[list, object]:
    """Every message decoded by the stock reader and decoder, and the file's summary."""
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        out = [(channel.topic, schema.name, message.log_time, decoded)
               for schema, channel, message, decoded in reader.iter_decoded_messages()]
        return out, reader.get_summary()


def test_info_reports_a_recorded_run(stand_log: Path, tools) -> None:
    """Counts, rates, CRC and summary of a real fake-stand run agree with the stock reader."""
    stock = tools.stock_messages(stand_log)
    per_topic = collections.Counter(m[0] for m in stock)
    res = tools.swingstrike("log", "info", str(stand_log), "--json")
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    assert info["finalised"] and info["summary"] and not info["damaged"]
    assert info["messages"] == len(stock)
    assert {t["topic"]: t["messages"] for t in info["topics"]} == dict(per_topic)
    assert all(t["undecodable"] == 0 for t in info["topics"])
    ch = info["chunks"]
    assert ch["total"] >= 4 and ch["ok"] == ch["total"] and ch["crc_checked"] == ch["total"]
    assert ch["bad"] == [] and ch["compression"] == ["zstd"]
    probe = next(t for t in info["topics"] if t["topic"] == "ss/fake/probe")
    assert 80 < probe["rate_hz"] < 120 and probe["schema"] == "swingstrike.Probe"
    assert 1.5 < info["duration_s"] < 6
    assert info["start_ns"] == min(m[3] for m in stock)
    assert info["end_ns"] == max(m[3] for m in stock)
    assert info["summary_statistics"]["messages"] == len(stock)
    assert info["metadata"]["swingstrike"]["clock"] == "monotonic_ns"
    text = tools.swingstrike("log", "info", str(stand_log))
    assert text.returncode == 0
    assert "finalised, summary present" in text.stdout and "ss/fake/probe" in text.stdout
    assert "swingstrike.Heartbeat" in text.stdout and "Traceback" not in text.stderr


def test_file_schema_decoder_agrees_with_stock_decoder(stand_log: Path) -> None:
    """Classes built from the file's own FileDescriptorSets decode every message like mcap_protobuf."""
    stock, _ = decode_all_stock(stand_log)
    ours = list(iter_decoded(stand_log))
    assert len(ours) == len(stock) > 100
    for (t1, s1, lt1, m1), (t2, s2, lt2, m2) in zip(stock, ours):
        assert (t1, s1, lt1) == (t2, s2, lt2)
        assert type(m2).DESCRIPTOR.full_name == s1
        assert m2.SerializeToString(deterministic=True) == m1.SerializeToString(deterministic=True)
        assert MessageToDict(m2) == MessageToDict(m1)
    # the built classes are not the generated ones, and nothing of swingstrike.msgs is needed
    code = ("import sys; from swingstrike.logs.merged import iter_decoded; "
            f"n = sum(1 for _ in iter_decoded({str(stand_log)!r})); "
            "print(n, 'swingstrike.msgs' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == [str(len(stock)), "False"]


def test_info_counts_frame_gaps_and_grabber_drops(write_log) -> None:
    """seq gaps, grabber restarts and the grabber's own header.dropped are counted per camera."""
    seqs = [0, 1, 2, 5, 6, 7, 8, 20, 21, 0, 1, 2, 4]      # gaps 3+11, a restart, then gap 1
    dropped = [4, 4, 5, 5, 6, 6, 6, 9, 9, 0, 0, 1, 2]     # +5 before the restart, +2 after
    path = write_log(frame_seqs=seqs, dropped=dropped)
    info = log_info(path)
    fs = info["frames"]["ss/camera/cam0/frames"]
    assert fs == {"frames": 13, "first_seq": 0, "last_seq": 4, "missing": 2 + 11 + 1,
                  "seq_resets": 1, "grabber_dropped": 5 + 2, "width": 160, "height": 120}
    assert info["finalised"] and not info["damaged"]


def _kill_recorder_mid_run(tmp_path: Path, disc_frame) -> tuple[Path, int, int]:
    """A recorder process recording probes and frames from this test, SIGKILLed after ~2.5 s."""
    launch, _ = launch_file(tmp_path)
    bus = load_launch(launch).bus
    session = open_session(bus, hub=True)
    log_dir = tmp_path / "logs"
    err = (tmp_path / "recorder.err").open("wb")
    proc = subprocess.Popen([sys.executable, "-m", "swingstrike.procs.recorder", "--launch",
                             str(launch), "--name", "recorder", "--run-dir", str(log_dir),
                             "--run-id", "killed"], cwd=REPO, stdout=err, stderr=err,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        probes = TypedPublisher(session, "ss/fake/probe", Probe)
        frames = TypedPublisher(session, "ss/camera/cam0/frames", Frame)
        deadline = time.monotonic() + 20
        while not (probes._pub.matching_status.matching and frames._pub.matching_status.matching):
            assert time.monotonic() < deadline and proc.poll() is None, \
                (tmp_path / "recorder.err").read_text()
            time.sleep(0.02)
        t_end = time.monotonic() + 2.5
        i = seq = 0
        while time.monotonic() < t_end:
            t = time.monotonic_ns()
            probes.put(Probe(t_ns=t, seq=i, payload=bytes(16)), t)
            if i % 8 == 0:
                seq += 3 if i == 80 else 1          # one gap of 2 frames, early on
                frames.put(disc_frame(seq - 1, t), t)
            i += 1
            time.sleep(0.005)
        t_kill = time.monotonic_ns()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        assert proc.returncode == -signal.SIGKILL
        return log_dir / "killed.mcap", t_kill, i
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        err.close()
        session.close()


def test_sigkilled_recorder_log_is_read_and_recovered(tmp_path: Path, tools) -> None:
    """A recorder killed with SIGKILL: info reads it up to its last complete chunk, recover finalises it."""
    broken, t_kill, _ = _kill_recorder_mid_run(tmp_path, tools.disc_frame)
    res = tools.swingstrike("log", "info", str(broken), "--json")
    assert res.returncode == 1, res.stdout + res.stderr     # 1: damaged
    info = json.loads(res.stdout)
    assert not info["finalised"] and not info["summary"] and info["damaged"]
    ch = info["chunks"]
    assert ch["total"] >= 3 and ch["ok"] == ch["total"] and ch["crc_checked"] == ch["total"]
    assert ("no footer" in info["stopped"]["reason"]
            or info["stopped"]["reason"].startswith("truncated"))
    n = info["messages"]
    counts = {t["topic"]: t["messages"] for t in info["topics"]}
    assert counts["ss/fake/probe"] > 150 and counts["ss/camera/cam0/frames"] > 15
    assert info["frames"]["ss/camera/cam0/frames"]["missing"] == 2
    # the recorder flushes every 0.5 s: what it lost is about one flush period
    assert (t_kill - info["end_ns"]) * 1e-9 < 1.5

    human = tools.swingstrike("log", "info", str(broken))
    assert "not finalised" in human.stdout and f"chunks: {ch['total']} complete" in human.stdout

    fixed = tmp_path / "fixed.mcap"
    res = tools.swingstrike("log", "recover", str(broken), "-o", str(fixed))
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"kept {n} messages from {ch['total']} chunks" in res.stdout
    assert "never reached the file" in res.stdout and "Traceback" not in res.stderr
    decoded, summary = decode_all_stock(fixed)
    assert len(decoded) == n
    assert summary is not None and summary.statistics.message_count == n
    seqs = [m.seq for topic, _, _, m in decoded if topic == "ss/fake/probe"]
    assert seqs == list(range(len(seqs))), "recovered probes are not a gapless prefix"
    assert collections.Counter(t for t, *_ in decoded) == collections.Counter(counts)
    again = tools.swingstrike("log", "info", str(fixed), "--json")
    assert again.returncode == 0 and json.loads(again.stdout)["finalised"]
    assert broken.stat().st_size > 0 and scan_log(broken).message_count == n  # source untouched
    refuse = tools.swingstrike("log", "recover", str(broken), "-o", str(fixed))
    assert refuse.returncode == 2 and "exists; pass --force" in refuse.stderr


def _cut(src: Path, dst: Path, size: int, tail: bytes = b"") -> Path:
    dst.write_bytes(src.read_bytes()[:size] + tail)
    return dst


def test_truncated_and_zero_filled_tails(write_log, tmp_path: Path, tools) -> None:
    """A cut inside a chunk, inside the summary, or a zero-filled tail: every complete chunk is kept."""
    good = write_log()
    clean = scan_log(good)
    units = clean.chunks
    assert len(units) >= 6 and clean.finalised
    third = units[2]
    before = sum(u.messages for u in units[:2])

    mid = _cut(good, tmp_path / "mid.mcap", third.offset + third.length // 2)
    res = tools.swingstrike("log", "info", str(mid), "--json")
    assert res.returncode == 1
    info = json.loads(res.stdout)
    assert info["chunks"]["total"] == 2 and info["messages"] == before
    assert info["stopped"]["offset"] == third.offset
    assert info["stopped"]["reason"].startswith(f"truncated CHUNK record at offset {third.offset}")
    assert info["stopped"]["truncated_tail"]["start_ns"] == third.start_ns
    rep = recover(mid)
    assert rep.kept_messages == before and rep.tail is not None
    assert len(decode_all_stock(rep.output)[0]) == before

    last = units[-1]
    in_summary = _cut(good, tmp_path / "summary.mcap", good.stat().st_size - 20)
    s = scan_log(in_summary)
    assert not s.finalised and s.data_end and s.message_count == clean.message_count
    assert len(s.good_units) == len(units) and s.stop_offset > last.offset

    zeros = _cut(good, tmp_path / "zeros.mcap", third.offset, bytes(4096))
    s = scan_log(zeros)
    assert s.invalid and s.stop_offset == third.offset and "opcode 0x00" in s.stop_reason
    assert s.message_count == before
    assert recover(zeros).kept_messages == before

    for name, data, message in (("empty.mcap", b"", "empty file"),
                                ("magic.mcap", good.read_bytes()[:5], "cut inside the MCAP magic"),
                                ("text.mcap", b"hello, not a log\n", "not an MCAP file")):
        (tmp_path / name).write_bytes(data)
        res = tools.swingstrike("log", "info", str(tmp_path / name))
        assert res.returncode == 2 and message in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
        with pytest.raises(LogError, match=message):
            recover(tmp_path / name, tmp_path / "out.mcap")
    assert not (tmp_path / "out.mcap").exists()
    res = tools.swingstrike("log", "recover", str(tmp_path / "missing.mcap"))
    assert res.returncode == 2 and "no such file" in res.stderr


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_corrupt_chunk_is_reported_and_skipped(write_log, tmp_path: Path, compression: str) -> None:
    """A flipped byte inside one chunk: info names it, recover keeps every other chunk."""
    good = write_log(compression=compression)
    clean = scan_log(good)
    victim = clean.chunks[1]
    data = bytearray(good.read_bytes())
    data[victim.data_offset + victim.compressed_size // 2] ^= 0x5A
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    info = log_info(bad)
    assert info["damaged"] and info["finalised"]
    assert [b["offset"] for b in info["chunks"]["bad"]] == [victim.offset]
    status = info["chunks"]["bad"][0]["status"]
    if compression == "none":
        assert status == "crc mismatch"
    else:
        assert status == "crc mismatch" or status.startswith("corrupt")
    assert info["messages"] == clean.message_count - victim.messages
    rep = recover(bad, tmp_path / "fixed.mcap")
    assert rep.kept_messages == clean.message_count - victim.messages
    assert [u.offset for u in rep.bad_units] == [victim.offset]
    decoded, summary = decode_all_stock(rep.output)
    assert len(decoded) == rep.kept_messages == summary.statistics.message_count
    lost = (victim.start_ns, victim.end_ns)
    assert not any(lost[0] <= lt <= lost[1] for _, _, lt, _ in decoded)
