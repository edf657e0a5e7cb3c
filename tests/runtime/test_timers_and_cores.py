"""Deadline timers of the Node main loop, and named core sets in launch.toml."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from swingstrike.runtime.config import BusConfig, LaunchError, ProcessConfig, load_launch
from swingstrike.runtime.node import Node

from conftest import REPO, free_port


def _node() -> Node:
    return Node(ProcessConfig(name="probe", module="x"),
                BusConfig(hub=f"tcp/127.0.0.1:{free_port()}"), install_signal_handlers=False)


def test_deadline_timer_runs_at_the_instants_it_returns() -> None:
    """The loop sleeps until exactly the next instant the callback asked for, not a poll."""
    node = _node()
    due = [time.monotonic() + 0.05 + 0.013 * k for k in range(8)]
    calls: list[tuple[float, float]] = []

    def tick() -> float:
        calls.append((time.monotonic(), due[len(calls)]))
        return due[len(calls)] if len(calls) < len(due) else time.monotonic() + 3600.0

    try:
        node.at_deadlines(tick, first_s=due[0])
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            node.spin_once()
    finally:
        node.close()
    assert len(calls) == len(due)
    for called_at, wanted in calls:
        assert called_at >= wanted - 1e-6, "called before its deadline"
    # late by the wake-up only (milliseconds at worst on a busy machine, never a period)
    assert max(c - w for c, w in calls) < 0.012


def test_deadline_timer_that_raises_is_retried_not_lost() -> None:
    node = _node()
    calls = []

    def tick() -> float:
        calls.append(time.monotonic())
        raise RuntimeError("boom")

    try:
        node.at_deadlines(tick)
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            node.spin_once()
    finally:
        node.close()
    assert 5 <= len(calls) <= 40 and node.errors == len(calls)


def test_a_periodic_timer_needs_a_positive_period() -> None:
    node = _node()
    try:
        with pytest.raises(ValueError, match="period"):
            node.every(0.0, lambda: None)
    finally:
        node.close()


def test_processes_name_core_sets(tmp_path: Path) -> None:
    launch = tmp_path / "launch.toml"
    launch.write_text('[cores]\nvision = [0]\nrest = [1, 2]\n'
                      '[process.a]\nmodule = "m"\ncores = "vision"\n'
                      '[process.b]\nmodule = "m"\ncores = "rest"\n'
                      '[process.c]\nmodule = "m"\ncores = [3]\n')
    cfg = load_launch(launch)
    assert [p.cores for p in cfg.processes] == [(0,), (1, 2), (3,)]


@pytest.mark.parametrize("text, why", [
    ('[cores]\nvision = [0]\n[process.a]\nmodule = "m"\ncores = "planning"\n', "names no set"),
    ('[cores]\nvision = []\n', "non-empty list"),
    ('[cores]\nvision = ["0"]\n', "non-empty list"),
    ('[cores]\nvision = [-1]\n', "non-empty list"),
    ('cores = 3\n', "must be a table"),
])
def test_bad_core_sets_are_refused_with_the_reason(tmp_path: Path, text: str, why: str) -> None:
    launch = tmp_path / "launch.toml"
    launch.write_text(text)
    with pytest.raises(LaunchError, match=why):
        load_launch(launch)


def test_default_layout_gives_the_vision_loop_a_core_of_its_own() -> None:
    """launch.toml: grabber and tracker share no core with planning, estimation, the
    simulated world or recording; the world runs at the stand's highest priority."""
    cfg = load_launch(REPO / "launch.toml")
    vision = {c for n in ("grabber", "tracker") for c in cfg.process(n).cores}
    assert vision
    for name in ("planner", "estimator", "sim_stand", "recorder", "sequencer", "scene",
                 "experiment"):
        assert not vision & set(cfg.process(name).cores), name
    top = max(p.rt_priority for p in cfg.processes)
    assert cfg.process("sim_stand").rt_priority == top > 0
    assert [p.name for p in cfg.processes if p.rt_priority == top] == ["sim_stand"]


@pytest.mark.parametrize("n", [1, 2, 7, 2048, 5000])
def test_heartbeat_percentiles_are_numpys(n: int) -> None:
    """The heartbeat's percentiles (sorted once) equal np.percentile's, over the last 2048."""
    import numpy as np

    from swingstrike.runtime.stats import Window

    values = np.random.default_rng(n).exponential(size=n)
    w = Window()
    for v in values:
        w.add(float(v))
    last = values[-2048:]
    want = [*np.percentile(last, [50, 90, 99]), last.max()]
    assert np.allclose(w.percentiles(), want, rtol=1e-12, atol=0.0)


def test_latest_inbox_keeps_its_depth_and_detached_samples_are_handed_over() -> None:
    """keep="latest" with depth 2 hands the loop the two newest messages in order and counts
    the older ones as dropped; a raw subscription's ``detach`` copy is what its handler gets."""
    from swingstrike.msgs import LogLine

    node = _node()
    got: list[str] = []
    raw: list[tuple[bytes, int]] = []
    try:
        with pytest.raises(ValueError, match="depth"):
            node.subscribe("ss/test/a", LogLine, got.append, keep="latest", depth=0)
        with pytest.raises(ValueError, match="raw"):
            node.subscribe("ss/test/a", LogLine, got.append, detach=lambda s: s)
        node.subscribe("ss/test/a", LogLine, lambda m: got.append(m.text), keep="latest",
                       depth=2)
        node.subscribe("ss/test/a", object,  # type: ignore[arg-type]
                       lambda d, ns: raw.append((d, ns)), raw=True,
                       detach=lambda s: s.payload.to_bytes())
        pub = node.publisher("ss/test/a", LogLine)
        for k in range(5):
            pub.put(LogLine(text=f"m{k}"))
        end = time.monotonic() + 2.0
        while sum(i.received for i in node._inboxes) < 10 and time.monotonic() < end:
            time.sleep(0.01)
        node.spin_once(timeout_s=0.0)
    finally:
        node.close()
    assert got == ["m3", "m4"]
    assert [LogLine.FromString(d).text for d, _ns in raw] == [f"m{k}" for k in range(5)]
    assert all(isinstance(d, bytes) for d, _ns in raw)
    assert node.dropped == 3
