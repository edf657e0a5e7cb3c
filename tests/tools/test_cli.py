"""The command line's own checks: flags that need another, values it cannot read, --version."""

from __future__ import annotations

import pytest

from swingstrike import __version__
from swingstrike.tools.cli import main


@pytest.mark.parametrize("args, named", [
    (["--trials", "5"], "--trials only goes with --op"),
    (["--seed", "3", "--summary", "s.json"], "--seed and --summary only go with --op"),
])
def test_trial_flags_without_an_operation_are_refused(args, named, capsys, tmp_path) -> None:
    assert main(["run", "--no-live", "--log-dir", str(tmp_path / "logs"), *args]) == 2
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith("error: ") and named in out[0], out
    assert not (tmp_path / "logs").exists()              # nothing started


@pytest.mark.parametrize("value", ["1,2,3", "a,b", "0.1", "nan,0"])
def test_a_bad_rest_position_is_named_not_a_lambda(value: str, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", "x.mcap", "--rest1", value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --rest1: " in err and "X,Y" in err and "lambda" not in err


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"swingstrike {__version__}"


@pytest.mark.parametrize("args, named", [
    (["--duration", "5"], "--duration cannot go with --replace"),
    (["--start", "2", "--loop"], "--start and --loop cannot go with --replace"),
])
def test_replace_refuses_the_flags_it_would_ignore(args, named, capsys, tmp_path) -> None:
    log = tmp_path / "run.mcap"
    log.write_bytes(b"")
    assert main(["replay", str(log), "--replace", "estimator", *args]) == 2
    out = capsys.readouterr()
    lines = (out.out + out.err).strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and named in lines[0], lines
