"""Real trials through the real processes, and hostile plans that must never move the arm."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from swingstrike.arm.stand_arm import load_arm
from swingstrike.msgs import ArmSetpoint, ArmState, StrikePlan
from swingstrike.evaluation.summary import SIM_BEHIND_S
from swingstrike.sim import WORLD_VOID_S
from swingstrike.runtime.bus import encoding_of

from conftest import REPO, client, launch_file, read_log

pytestmark = pytest.mark.integration


def test_operation_1_trials_end_to_end(tmp_path: Path, stand_factory) -> None:
    """Two seeded 'target' trials: observe, plan, strike, judged by the simulator's truth."""
    launch, _ = launch_file(tmp_path, template=REPO / "launch.toml")
    summary = tmp_path / "summary.json"
    stand = stand_factory(launch, args=("--op", "target", "--trials", "2", "--seed", "1",
                                        "--summary", str(summary), "--only", "recorder",
                                        "sim_stand", "grabber", "tracker", "estimator", "planner",
                                        "sequencer", "experiment"))
    assert stand.wait(180) == 0, stand.output
    s = json.loads(summary.read_text())
    assert s["trials"] == 2
    struck = 0
    for t in s["per_trial"]:
        why = (t["failure_mode"], t["last_refusal"], t["sim_lag_max_s"], t["events"],
               stand.output[-6000:])
        assert t["first_detection_s"] is not None and t["first_detection_s"] < 1.0, why
        if t["plan_committed_s"] is None:
            continue                # no strike this trial: the other one must succeed
        struck += 1
        assert t["strike_s"] is not None and t["strike_s"] > t["plan_committed_s"], why
        # the racket met the ball on time: within 0.1 s (the campaigns: median ~2 ms, tens
        # of ms when the estimate is off along the ball's track)
        assert abs(t["strike_time_error_s"]) < 0.1, why
    assert struck >= 1, s["per_trial"]
    # one trial of two succeeded; a void trial counts by what it would have been (how often
    # the world is late on a machine is a figure for the campaigns and the bench, not a test)
    would = [t for t in s["per_trial"]
             if t["success"] or t["failure_mode"].endswith("else a success")]
    assert would, s["per_trial"]
    # the stand's own real-time check: every trial's lag was measured (exactly 0 would
    # mean it was not), and a trial is void exactly when its world differed from the
    # stand's (a setpoint after its moment, or an output a field period late)
    for t in s["per_trial"]:
        assert t["sim_lag_max_s"] > 0.0, t
        differed = t["setpoints_late"] > 0 or t["sim_lag_max_s"] > WORLD_VOID_S
        assert differed == t["failure_mode"].startswith("void:"), t
    assert s["trials_world_late"] == sum(t["sim_lag_max_s"] > SIM_BEHIND_S for t in s["per_trial"])
    log = read_log(tmp_path / "logs")
    assert "ss/planner/plan" in log and "ss/arm/setpoint" in log and "ss/experiment/outcome" in log




def hostile_plans(q_ok: list[float], now_s: float) -> list[StrikePlan]:
    """Plans a broken or malicious planner could send, every one marked feasible+committed."""
    nan = float("nan")
    plans = []

    def plan(pid: int, q0, qi, q1, t_s, speed) -> StrikePlan:
        p = StrikePlan(plan_id=pid, feasible=True, committed=True, strike_time_s=t_s,
                       racket_speed_m_s=speed, trial=0)
        p.q_p0.extend(q0)
        p.q_impact.extend(qi)
        p.q_p1.extend(q1)
        return p

    far = [3.0, 3.0, -5.0, 3.0, 2.0, 5.0]                  # outside the joint limits
    wild = [q + 0.9 for q in q_ok]                          # inside, but not a strike line
    plans.append(plan(1, [nan] * 6, q_ok, q_ok, now_s + 3.0, 0.5))
    plans.append(plan(2, far, far, far, now_s + 3.0, 0.5))
    plans.append(plan(3, q_ok, wild, q_ok, now_s + 3.0, 0.5))
    plans.append(plan(4, q_ok, q_ok, q_ok, now_s - 1.0, 0.5))            # in the past
    plans.append(plan(5, q_ok, q_ok, q_ok, now_s + 3.0, 100.0))          # absurd speed
    plans.append(plan(6, q_ok, q_ok, q_ok, math.inf, 0.5))
    plans.append(plan(7, q_ok[:3], q_ok, q_ok, now_s + 3.0, 0.5))        # malformed
    return plans


def test_hostile_plans_never_produce_a_setpoint_beyond_the_limits(tmp_path: Path,
                                                                   stand_factory) -> None:
    launch, hub = launch_file(tmp_path, template=REPO / "launch.toml")
    stand = stand_factory(launch, duration=16, args=("--only", "recorder", "sim_stand",
                                                     "sequencer"))
    stand.wait_for(r"started sequencer")
    session = client(hub)
    states: list[ArmState] = []
    session.declare_subscriber("ss/arm/state", lambda s: states.append(
        ArmState.FromString(s.payload.to_bytes())))
    try:
        deadline = time.monotonic() + 20
        while len(states) < 50 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert states, stand.output
        time.sleep(3.0)                                      # the arm reaches its ready pose
        q_ok = list(states[-1].q)
        for p in hostile_plans(q_ok, time.monotonic()):
            session.put("ss/planner/plan", p.SerializeToString(), encoding=encoding_of(StrikePlan))
            time.sleep(0.2)
        session.put("ss/planner/plan", b"\xff\x00garbage", encoding=encoding_of(StrikePlan))
        time.sleep(2.0)
        q_after = np.array(states[-1].q)
    finally:
        session.close()
    assert stand.wait(60) == 0, stand.output
    assert np.max(np.abs(q_after - np.array(q_ok))) < 1e-3, "a hostile plan moved the arm"
    assert stand.output.count("plan refused") + stand.output.count("rejected input on plan") >= 5
    arm = load_arm()
    lim = arm.limits
    log = read_log(tmp_path / "logs")
    setpoints = [ArmSetpoint.FromString(m.data) for m in log["ss/arm/setpoint"]]
    assert len(setpoints) > 200
    for sp in setpoints:
        q, dq, ddq = (np.array(v) for v in (sp.q, sp.dq, sp.ddq))
        assert np.all(np.isfinite(q)) and np.all(q >= lim.q_min - 1e-9) and np.all(q <= lim.q_max + 1e-9)
        assert np.all(np.abs(dq) <= lim.dq_max * (1 + 1e-6))
        assert np.all(np.abs(ddq) <= lim.ddq_max * (1 + 1e-6))
    for m in log["ss/arm/state"]:
        st = ArmState.FromString(m.data)
        q, dq = np.array(st.q), np.array(st.dq)
        assert np.all(q >= lim.q_min - 1e-9) and np.all(q <= lim.q_max + 1e-9)
        assert np.all(np.abs(dq) <= lim.dq_max * (1 + 1e-6))
