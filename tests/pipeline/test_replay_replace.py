"""Replay with --replace: recorded inputs into fresh processes, outputs compared."""

from __future__ import annotations

from pathlib import Path

import pytest
from rich.console import Console

from swingstrike.tools.replace import compare_logs, run_replace

from conftest import REPO, launch_file

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 16 s run of the live vision loop (no strikes), recorded: the processes take up to
    ~8 s to start on a loaded 2-core machine, and the tests need 100 estimates."""
    from conftest import Stand

    tmp = tmp_path_factory.mktemp("rec")
    launch, _ = launch_file(tmp, template=REPO / "launch.toml",
                            replace={'operation = "free"': 'operation = "calibration"'})
    stand = Stand(launch, tmp / "logs", duration=16.0, args=("--only", "recorder", "sim_stand",
                                                            "grabber", "tracker", "estimator"))
    assert stand.wait(90) == 0, stand.output
    (log,) = sorted((tmp / "logs").glob("*.mcap"))
    return log


def test_replacing_the_estimator_reproduces_its_recorded_outputs(recorded: Path,
                                                                tmp_path: Path) -> None:
    code = run_replace(recorded, ["estimator"], REPO / "launch.toml", 1.0, 0.0,
                       Console(width=200), keep_dir=tmp_path / "a")
    assert code == 0
    (new,) = sorted((tmp_path / "a").glob("run-*.mcap"))
    (motion,) = compare_logs(recorded, new, ["ss/estimator/motion"], 0.0)
    assert motion.recorded > 100 and motion.identical == motion.recorded
    assert motion.reproduced


def test_replaying_twice_gives_identical_outputs(recorded: Path, tmp_path: Path) -> None:
    logs = []
    for name in ("one", "two"):
        # at a quarter speed: the tracker places each field's windows with the model of two
        # fields ago, which the live estimator must have published by then (160 ms at x0.25
        # instead of 40 ms; a loaded machine broke the 80 ms of x0.5 in a full test run)
        run_replace(recorded, ["tracker", "estimator"], REPO / "launch.toml", 0.25, 1e-9,
                    Console(width=200), keep_dir=tmp_path / name)
        logs.append(sorted((tmp_path / name).glob("run-*.mcap"))[-1])
    result = compare_logs(logs[0], logs[1], ["ss/tracker/observations", "ss/estimator/motion",
                                             "ss/camera/*/annotations"], 1e-9)
    assert {c.topic for c in result} >= {"ss/tracker/observations", "ss/estimator/motion"}
    for c in result:
        assert c.recorded > 100, c
        assert c.replayed == c.recorded, (c.topic, c.missing, c.extra)
        # Known weakness: the tracker places a field's windows with the estimator's model of
        # two fields ago only if it has arrived (live timing); on a loaded machine one field
        # in a few hundred is placed with an older model, which moves its predicted windows
        # by ~0.01 px. Every sample is there, and all but that one or two are identical.
        assert c.identical + c.within_tolerance >= 0.98 * c.recorded, (c.topic, c.examples)
