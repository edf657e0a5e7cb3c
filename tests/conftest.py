"""Shared test helpers: free ports, launch files, a supervised stand in a subprocess."""

from __future__ import annotations

import atexit
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FAKE_LAUNCH = REPO / "tests" / "launch" / "fake.toml"

# Every process a test starts (through a supervisor or by hand) finds the test fakes
# (python -m fakes.NAME), and reads and writes a per-user data directory of the test run's
# own, never the user's calibration.
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(REPO / "tests"), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))])
os.environ["SWINGSTRIKE_DATA_DIR"] = tempfile.mkdtemp(prefix="swingstrike-test-data-")
atexit.register(shutil.rmtree, os.environ["SWINGSTRIKE_DATA_DIR"], True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def launch_file(tmp_path: Path, template: Path = FAKE_LAUNCH, extra: str = "",
                replace: dict[str, str] | None = None) -> tuple[Path, str]:
    """A copy of ``template`` on a free hub port, with ``extra`` TOML appended."""
    port = free_port()
    text = re.sub(r'hub = "tcp/127\.0\.0\.1:\d+"', f'hub = "tcp/127.0.0.1:{port}"',
                  template.read_text())
    for old, new in (replace or {}).items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "launch.toml"
    path.write_text(text + "\n" + extra)
    return path, f"tcp/127.0.0.1:{port}"


class Stand:
    """``swingstrike run`` in a subprocess with its output collected line by line."""

    def __init__(self, launch: Path, log_dir: Path, duration: float | None = None,
                 args: tuple[str, ...] = ()) -> None:
        cmd = [sys.executable, "-m", "swingstrike", "run", "--launch", str(launch),
               "--log-dir", str(log_dir), "--no-live", *args]
        if duration is not None:
            cmd += ["--duration", str(duration)]
        self.log_dir = log_dir
        self.lines: list[tuple[float, str]] = []
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, cwd=REPO,
                                     env=dict(os.environ, PYTHONUNBUFFERED="1"))
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for raw in iter(self.proc.stdout.readline, b""):
            self.lines.append((time.monotonic(), raw.decode("utf-8", "replace").rstrip()))

    @property
    def output(self) -> str:
        return "\n".join(line for _, line in self.lines)

    def wait_for(self, pattern: str, timeout: float = 20.0, after: float = 0.0) -> re.Match:
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for t, line in list(self.lines):
                if t >= after:
                    m = rx.search(line)
                    if m:
                        return m
            if self.proc.poll() is not None and time.monotonic() > deadline - timeout + 1:
                time.sleep(0.2)
                for t, line in list(self.lines):
                    if t >= after and rx.search(line):
                        return rx.search(line)  # type: ignore[return-value]
                raise AssertionError(f"stand exited before {pattern!r}:\n{self.output}")
            time.sleep(0.02)
        raise AssertionError(f"timed out waiting for {pattern!r}:\n{self.output}")

    def wait(self, timeout: float = 60.0) -> int:
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            raise AssertionError(f"stand did not end in {timeout} s:\n{self.output}") from None
        self._reader.join(2)
        return code

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def children_of(pid: int) -> list[tuple[int, str]]:
    """(pid, cmdline) of the live children of ``pid`` (from /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as f:
                stat = f.read().rsplit(b")", 1)[1].split()
            if int(stat[1]) != pid or stat[0] == b"Z":
                continue
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode()
            out.append((int(entry), cmd))
        except (OSError, ValueError, IndexError):
            continue
    return out


def client(hub: str):
    """A plain zenoh peer session of the test, joined to a stand's hub."""
    import json

    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
    conf.insert_json5("connect/endpoints", json.dumps([hub]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def read_log(log_dir: Path) -> dict[str, list]:
    """Every message of the single MCAP in ``log_dir``, by topic (stock mcap reader)."""
    from mcap.reader import make_reader

    (path,) = sorted(log_dir.glob("*.mcap"))
    out: dict[str, list] = {}
    with path.open("rb") as f:
        for _s, ch, msg in make_reader(f).iter_messages():
            out.setdefault(ch.topic, []).append(msg)
    return out


def shm_segments() -> set[str]:
    try:
        return set(os.listdir("/dev/shm"))
    except FileNotFoundError:
        return set()


def _mapped_by_this_process() -> set[str]:
    """/dev/shm names the test process itself maps (its own zenoh client sessions)."""
    try:
        with open("/proc/self/maps") as f:
            return {line.rsplit("/dev/shm/", 1)[1].split()[0] for line in f if "/dev/shm/" in line}
    except OSError:
        return set()


def stand_processes() -> list[tuple[int, str]]:
    """(pid, cmdline) of every live stand process on the machine (a supervisor or a process
    it launched), this test process aside."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode(errors="replace")
            with open(f"/proc/{entry}/stat", "rb") as f:
                zombie = f.read().rsplit(b")", 1)[1].split()[0] == b"Z"
        except OSError:
            continue
        if not zombie and ("swingstrike.runtime.launcher" in cmd or "swingstrike.tools.cli" in cmd
                           or re.search(r"(^|[/ ])swingstrike run", cmd)):
            out.append((int(entry), cmd))
    return out


def quiet_shm_segments(timeout_s: float = 15.0) -> set[str]:
    """:func:`shm_segments` once no stand process of an earlier test is still alive (one
    still starting or stopping may create or leave a segment that is not the next test's)."""
    deadline = time.monotonic() + timeout_s
    while stand_processes() and time.monotonic() < deadline:
        time.sleep(0.1)
    return shm_segments()


def leaked_shm(before: set[str], grace_s: float = 3.0) -> set[str]:
    """Shared-memory segments that appeared since ``before`` and are still there after
    ``grace_s`` (zenoh unlinks some from a background thread), other than the test
    process's own: what a stand left behind."""
    deadline = time.monotonic() + grace_s
    while True:
        new = shm_segments() - before - _mapped_by_this_process()
        if not new or time.monotonic() > deadline:
            return new
        time.sleep(0.2)


@pytest.fixture
def stand_factory(tmp_path: Path) -> Iterator:
    stands: list[Stand] = []

    def make(launch: Path, duration: float | None = None, args: tuple[str, ...] = ()) -> Stand:
        s = Stand(launch, tmp_path / "logs", duration, args)
        stands.append(s)
        return s

    yield make
    for s in stands:
        s.stop()
