"""A trial starts at the reset command's start_ns: the stand re-hangs the balls then, and the
tracker treats no field exposed before it as the new trial's."""

from __future__ import annotations

import time
from pathlib import Path

from swingstrike.msgs import BallObservations, ExperimentCommand, SimTruth
from swingstrike.msgs.planning_pb2 import Operation
from swingstrike.runtime.bus import encoding_of

from conftest import REPO, client, launch_file, read_log

HANG_DELAY_S = 0.4


def test_the_balls_are_re_hung_at_the_commands_start_time(tmp_path: Path, stand_factory) -> None:
    launch, hub = launch_file(tmp_path, template=REPO / "launch.toml")
    stand = stand_factory(launch, duration=16, args=("--only", "recorder", "sim_stand",
                                                     "grabber", "tracker"))
    stand.wait_for(r"started tracker")
    session = client(hub)
    tracked: list[int] = []
    session.declare_subscriber("ss/tracker/observations", lambda s: tracked.append(
        sum(b.found for b in BallObservations.FromString(s.payload.to_bytes()).balls)))
    try:
        # the background, then tracked balls: wait for 15 fields with both balls found
        deadline = time.monotonic() + 12.0
        while sum(n == 2 for n in tracked) < 15 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert sum(n == 2 for n in tracked) >= 15, stand.output
        sent_ns = time.monotonic_ns()
        start_ns = sent_ns + int(HANG_DELAY_S * 1e9)
        cmd = ExperimentCommand(t_ns=sent_ns, trial=7, operation=Operation.OPERATION_TARGET,
                                seed=11, action="reset", start_ns=start_ns)
        session.put("ss/experiment/command", cmd.SerializeToString(),
                    encoding=encoding_of(ExperimentCommand))
        time.sleep(2.0)
    finally:
        session.close()
    assert stand.wait(60) == 0, stand.output
    log = read_log(tmp_path / "logs")
    truths = [SimTruth.FromString(m.data) for m in log["ss/sim/truth"]]
    first_new = min(t.t_ns for t in truths if t.trial == 7)
    last_old = max(t.t_ns for t in truths if t.trial != 7)
    # re-hung at start_ns (truth at 25 Hz, every 40 ms of the stand's own time), not when
    # the command arrived: never before it; later only if a loaded machine delayed the
    # command past it
    assert start_ns <= first_new and last_old >= start_ns - 50_000_000
    assert last_old < first_new
    exposures = [BallObservations.FromString(m.data).exposure_ns
                 for m in log["ss/tracker/observations"]]
    before = [e for e in exposures if e < sent_ns]
    after = [e for e in exposures if e >= start_ns]
    assert len(before) > 10 and len(after) > 20      # tracked before and after the reset
    # no field exposed while the balls were being re-hung was tracked
    # (a field exposed right after the command may be tracked before the command arrives)
    assert len([e for e in exposures if sent_ns + 100_000_000 < e < start_ns]) <= 1
