"""The simulated world keeps the clock, and says so loudly when it cannot."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from swingstrike.msgs import Frame, Heartbeat, SimTruth
from swingstrike.sim.stand_file import camera_config

from conftest import REPO, client, launch_file, read_log

pytestmark = pytest.mark.integration


def test_a_stalled_world_reports_its_lag_and_warns(tmp_path: Path, stand_factory) -> None:
    """SIGSTOP the simulated stand for 0.4 s: its next truth message carries the lag, its
    heartbeat status says it is behind, and it logs an error; before the stall every field
    went out at the end of its exposure, on the physics step grid."""
    launch, hub = launch_file(tmp_path, template=REPO / "launch.toml")
    stand = stand_factory(launch, duration=14, args=("--only", "recorder", "sim_stand"))
    stand.wait_for(r"started sim_stand")
    session = client(hub)
    truths: list[tuple[float, SimTruth]] = []
    beats: list[Heartbeat] = []
    session.declare_subscriber("ss/sim/truth", lambda s: truths.append(
        (time.monotonic(), SimTruth.FromString(s.payload.to_bytes()))))
    session.declare_subscriber("ss/heartbeat/sim_stand", lambda s: beats.append(
        Heartbeat.FromString(s.payload.to_bytes())))
    try:
        deadline = time.monotonic() + 20
        while not beats and time.monotonic() < deadline:
            time.sleep(0.1)
        assert beats, stand.output
        time.sleep(2.0)
        stalled_at = time.monotonic()
        os.kill(beats[-1].pid, signal.SIGSTOP)
        time.sleep(0.4)
        os.kill(beats[-1].pid, signal.SIGCONT)
        time.sleep(2.5)
    finally:
        session.close()
    assert stand.wait(60) == 0, stand.output
    before = [t.world_lag_max_s for at, t in truths if at < stalled_at - 0.1]
    after = [t.world_lag_max_s for at, t in truths if at > stalled_at]
    assert len(before) > 20 and after
    assert max(after) > 0.3, max(after)
    assert max(before) < 0.3
    assert any("behind real time" in hb.status for hb in beats), [hb.status for hb in beats]
    assert "simulated world is" in stand.output and "behind real time" in stand.output
    # no field went out before its exposure had ended (the camera cannot send the future)
    log = read_log(tmp_path / "logs")
    fields = [Frame.FromString(m.data).header for m in log["ss/sim/camera/cam0"]]
    half_exposure_ns = 0.5e9 * camera_config(None).exposure_s
    assert len(fields) > 100
    assert all(h.published_ns >= h.exposure_ns + half_exposure_ns - 1e3 for h in fields)
