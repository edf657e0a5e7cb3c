"""The packaged defaults and the per-user data directory (swingstrike.resources)."""

from __future__ import annotations

from pathlib import Path

import pytest

from swingstrike import resources
from swingstrike.calibration_file import load_calibration

from conftest import REPO


def test_the_packaged_defaults_are_the_trees_own_files() -> None:
    assert resources.default_launch().read_bytes() == (REPO / "launch.toml").read_bytes()
    assert (resources.schema_root() / "swingstrike" / "msgs" / "vision.proto").is_file()
    assert resources.default_stand().samefile(REPO / "swingstrike" / "data" / "stand.toml")


def test_a_missing_packaged_file_says_to_reinstall() -> None:
    with pytest.raises(FileNotFoundError, match="reinstall"):
        resources.packaged("no-such-file.toml")


def test_the_user_data_dir_follows_the_environment(monkeypatch: pytest.MonkeyPatch,
                                                   tmp_path: Path) -> None:
    monkeypatch.setenv("SWINGSTRIKE_DATA_DIR", str(tmp_path / "own"))
    assert resources.user_data_dir() == tmp_path / "own"
    monkeypatch.delenv("SWINGSTRIKE_DATA_DIR")
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert resources.user_data_dir() == tmp_path / "xdg" / "swingstrike"
    monkeypatch.delenv("XDG_DATA_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert resources.user_data_dir() == tmp_path / "home" / ".local" / "share" / "swingstrike"


def test_the_pipeline_reads_the_users_calibration_once_there_is_one(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("SWINGSTRIKE_DATA_DIR", str(tmp_path))
    packaged = resources.packaged(resources.CALIBRATION_NAME)
    assert resources.default_calibration() == packaged      # none made yet
    shipped = load_calibration()
    # the user's own: the packaged one with ball 1's alpha changed
    text = packaged.read_text()
    own_alpha = shipped[0].alpha_per_s * 2.0 + 1e-3
    lines, seen = [], False
    for line in text.splitlines():
        if line.startswith("alpha_per_s") and not seen:
            line, seen = f"alpha_per_s = {own_alpha!r}", True
        lines.append(line)
    assert seen
    resources.user_calibration().write_text("\n".join(lines) + "\n")
    assert resources.default_calibration() == tmp_path / "calibration.toml"
    assert load_calibration()[0].alpha_per_s == pytest.approx(own_alpha)
    assert load_calibration(packaged)[0].alpha_per_s == shipped[0].alpha_per_s
