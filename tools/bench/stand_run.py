"""A bench run of the whole stand: its launch file, ``swingstrike run``, CPU per process (/proc)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from swingstrike.resources import default_launch


def say(text: str) -> None:
    """One progress line of a bench stage, indented under the stage's name."""
    print(f"  {text}", flush=True)


def stand_launch(out: Path, port: int, *, template: Path | None = None) -> Path:
    """A copy of the default launch file on its own hub ``port``."""
    text = (template or default_launch()).read_text()
    text, n = re.subn(r'hub = "tcp/127\.0\.0\.1:\d+"', f'hub = "tcp/127.0.0.1:{port}"', text)
    if n != 1:
        raise RuntimeError("launch.toml: no [bus] hub on loopback to move to a free port")
    path = out / f"launch-{port}.toml"
    path.write_text(text)
    return path


def _proc_tree(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            for t in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{t}/children") as f:
                    todo += [int(c) for c in f.read().split()]
        except OSError:
            pass
    return out


def cpu_seconds_by_process(root_pid: int) -> dict[tuple[int, str], float]:
    """CPU time (user + sys, s) of the supervisor ``root_pid`` and each process under it,
    keyed by (pid, launch.toml name); the supervisor is "supervisor"."""
    tick = os.sysconf("SC_CLK_TCK")
    res = {}
    for p in _proc_tree(root_pid):
        try:
            with open(f"/proc/{p}/stat") as f:
                st = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{p}/cmdline") as f:
                cmd = f.read().split("\0")
        except OSError:
            continue
        name = next((cmd[i + 1] for i, c in enumerate(cmd[:-1]) if c == "--name"),
                    "supervisor" if p == root_pid else f"pid{p}")
        res[(p, name)] = (int(st[11]) + int(st[12])) / tick
    return res


@dataclass
class StandRun:
    """One run of the stand: its exit status, output, CPU per process and its log."""

    returncode: int
    output: str
    cpu_percent: dict[str, float]
    log: Path | None
    seconds: float
    started_ns: int                 # monotonic clock when ``swingstrike run`` was started


def run_stand(launch: Path, log_dir: Path, *, seconds: float | None, warmup_s: float = 6.0,
              args: tuple[str, ...] = (), during: Callable[[float], None] | None = None,
              timeout_s: float = 900.0) -> StandRun:
    """Run ``swingstrike run`` on ``launch``; measure each process's CPU from ``warmup_s``
    after the start until ``seconds`` (or until the run ends by itself, for campaigns).
    ``during(t)`` is called about every 0.5 s with the time since the start."""
    cmd = [sys.executable, "-m", "swingstrike", "run", "--launch", str(launch), "--no-live",
           "--log-dir", str(log_dir), *args]
    if seconds is not None:
        cmd += ["--duration", str(seconds + 2.0)]
    out_path = log_dir / "stand-output.txt"
    log_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    started_ns = time.monotonic_ns()
    with out_path.open("wb") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)
        a: dict | None = None
        ta = tb = t0
        b: dict = {}
        try:
            while proc.poll() is None:
                t = time.monotonic() - t0
                if a is None and t >= warmup_s:
                    a, ta = cpu_seconds_by_process(proc.pid), time.monotonic()
                if a is not None and (seconds is None or t <= seconds):
                    snap = cpu_seconds_by_process(proc.pid)
                    if len(snap) > 1:
                        # each process's latest reading: one that has already ended (a
                        # campaign's stand stopping) keeps its last one
                        b.update(snap)
                        tb = time.monotonic()
                if during is not None:
                    during(t)
                if t > timeout_s:
                    raise RuntimeError(f"the stand ran past {timeout_s:.0f} s")
                time.sleep(0.5)
        finally:
            if proc.poll() is None:
                proc.send_signal(2)
                try:
                    proc.wait(20)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
    per: dict[str, float] = {}
    if a is not None and tb > ta:
        for k, v in b.items():
            per[k[1]] = per.get(k[1], 0.0) + 100.0 * (v - a.get(k, 0.0)) / (tb - ta)
    logs = sorted(log_dir.glob("*.mcap"))
    return StandRun(proc.returncode, out_path.read_text(errors="replace"), per,
                    logs[-1] if logs else None, tb - ta, started_ns)
