"""`swingstrike run` refuses bad params in one line, exit status 2, before any process opens the bus.

Each case is a refusal: every process checks its params at its start gate, before any opens the
bus, so these runs end in seconds without a stand.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import FAKE_LAUNCH, REPO, free_port


def _launch_copy(tmp_path: Path) -> Path:
    """launch.toml on a free hub port (should the refusal ever fail, no clash with a stand)."""
    text = re.sub(r'hub = "tcp/127\.0\.0\.1:\d+"', f'hub = "tcp/127.0.0.1:{free_port()}"',
                  (REPO / "launch.toml").read_text())
    path = tmp_path / "launch.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("setting, expected", [
    ("sequencer.rate_hz=0",
     "error: sequencer: bad param rate_hz = 0: must be a finite number > 0 and <= 1000"),
    ("tracker.annotations=maybe",
     "error: tracker: bad param annotations = 'maybe': must be true or false"),
])
def test_run_refuses_a_bad_set_with_one_line_and_status_2(tmp_path: Path, setting: str,
                                                          expected: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "swingstrike", "run", "--launch", str(_launch_copy(tmp_path)),
         "--log-dir", str(tmp_path / "logs"), "--no-live", "--duration", "1",
         "--set", setting],
        cwd=REPO, capture_output=True, text=True, timeout=180,
        env=dict(os.environ, PYTHONUNBUFFERED="1"))
    lines = [line for line in (proc.stdout + proc.stderr).splitlines() if line.strip()]
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert len(lines) == 1, lines
    assert lines[0].startswith(expected), lines[0]
    assert not (tmp_path / "logs").exists()          # nothing started: not even the log dir


@pytest.mark.parametrize("entry", [
    ["swingstrike.runtime.launcher", "fakes.fake_publisher"],
    ["fakes.fake_publisher"],
], ids=["launcher", "by-hand"])
def test_a_process_started_alone_refuses_a_bad_param_before_its_node(entry: list[str]) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", *entry, "--launch", str(FAKE_LAUNCH), "--name", "publisher",
         "--param", "rate_hz=-1"],
        cwd=REPO, capture_output=True, text=True, timeout=60)
    lines = [line for line in (proc.stdout + proc.stderr).splitlines() if line.strip()]
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert lines == ["ERROR   publisher: bad param rate_hz = -1: must be a finite number > 0 "
                     "and <= 10000"]          # one line, and no "started pid" of a node
