"""One stand description per run: `swingstrike run --stand FILE` or the launch file's
[stand] file reaches every process that reads a stand, and a bad one is refused at once."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, free_port
from swingstrike.resources import default_stand
from swingstrike.runtime.config import LaunchError, load_launch


def _launch_copy(tmp_path: Path, extra: str = "") -> Path:
    text = re.sub(r'hub = "tcp/127\.0\.0\.1:\d+"', f'hub = "tcp/127.0.0.1:{free_port()}"',
                  (REPO / "launch.toml").read_text())
    path = tmp_path / "launch.toml"
    path.write_text(text + extra)
    return path


def _bad_stand(tmp_path: Path) -> Path:
    path = tmp_path / "bad-stand.toml"
    path.write_text(default_stand().read_text().replace("tool_offset_m = 0.15",
                                                        "tool_offset = 0.15"))
    return path


def test_the_launch_files_stand_is_a_path_beside_it(tmp_path: Path) -> None:
    launch = load_launch(_launch_copy(tmp_path, '\n[stand]\nfile = "mine/stand.toml"\n'))
    assert launch.stand == (tmp_path / "mine" / "stand.toml").resolve()
    assert load_launch(_launch_copy(tmp_path)).stand is None
    with pytest.raises(LaunchError, match=r"\[stand\]: only the key 'file' is valid"):
        load_launch(_launch_copy(tmp_path, '\n[stand]\npath = "stand.toml"\n'))


@pytest.mark.parametrize("how", ["--stand", "[stand] file"])
def test_a_bad_stand_refuses_the_run_in_one_line_before_anything_starts(tmp_path: Path,
                                                                       how: str) -> None:
    bad = _bad_stand(tmp_path)
    if how == "--stand":
        launch, flags = _launch_copy(tmp_path), ["--stand", str(bad)]
    else:
        launch, flags = _launch_copy(tmp_path, f'\n[stand]\nfile = "{bad.name}"\n'), []
    proc = subprocess.run(
        [sys.executable, "-m", "swingstrike", "run", "--launch", str(launch),
         "--log-dir", str(tmp_path / "logs"), "--no-live", "--duration", "1", *flags],
        cwd=REPO, capture_output=True, text=True, timeout=120)
    lines = [line for line in (proc.stdout + proc.stderr).splitlines() if line.strip()]
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    assert str(bad) in lines[0] and "[racket]: unknown key(s) tool_offset" in lines[0]
    assert not (tmp_path / "logs").exists()


def test_a_process_reads_the_runs_stand_unless_it_names_its_own(tmp_path: Path) -> None:
    """The estimator started by hand with the run's --stand reads that file (and refuses
    it); with its own ``stand`` param it reads its own and starts."""
    bad = _bad_stand(tmp_path)
    launch = _launch_copy(tmp_path)
    base = [sys.executable, "-m", "swingstrike.procs.estimator", "--launch", str(launch),
            "--name", "estimator", "--run-dir", str(tmp_path), "--stand", str(bad)]
    proc = subprocess.run(base, cwd=REPO, capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f"cannot start: {bad}" in proc.stderr and "tool_offset" in proc.stderr
    # its own param wins over the run's: it starts; stop it once it says so
    own = subprocess.Popen([*base, "--param", f"stand={default_stand()}"], cwd=REPO,
                           stderr=subprocess.PIPE, text=True,
                           env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        seen = []
        for line in own.stderr:         # type: ignore[union-attr]
            seen.append(line)
            if "calibration:" in line or "cannot start" in line:
                break
        assert any("calibration:" in line for line in seen), seen
    finally:
        own.terminate()
        own.wait(timeout=30)
