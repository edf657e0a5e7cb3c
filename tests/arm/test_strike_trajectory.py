"""Strike motions: impact at t_s, limits, straight strike line, tau logic, refusals, aborts."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swingstrike.tools.bench.arm import STREAM_RATE_HZ, ready_configuration, strike_cases
from swingstrike.arm.controller import ArmController, ControllerConfig
from swingstrike.arm.puma560 import Puma560
from swingstrike.arm.joint_motion import JointState, stop_motion
from swingstrike.arm.strike_trajectory import (
    StrikeMotion,
    StrikeTrajectoryConfig,
    plan_strike_motion,
    strike_configurations,
)
from swingstrike.refusal import Refusal, RefusalReason

ARM = Puma560()
LIM = ARM.limits
Q_READY = ready_configuration(ARM)
CFG = StrikeTrajectoryConfig()
LINE_TOLERANCE_M = 1e-4  # stated straightness of the strike segment


@functools.lru_cache(maxsize=1)
def valid_cases() -> tuple[tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]], ...]:
    """(contact, normal, (q_p0, q_impact, q_p1)) for feasible strikes of ball 1's region."""
    out = []
    for case in strike_cases(0.15, 3, (0.0, 90.0)):
        cfgs = strike_configurations(ARM, impact_m=case.contact_m, normal=case.normal,
                                     q_near=Q_READY)
        if not isinstance(cfgs, Refusal):
            out.append((case.contact_m, case.normal, cfgs))
    return tuple(out)


def plan(k: int, *, t_now: float = 0.0, t_s: float = 2.5, speed: float = 0.8,
         start: JointState | None = None,
         config: StrikeTrajectoryConfig = CFG) -> StrikeMotion | Refusal:
    _, _, (q0, qi, q1) = valid_cases()[k]
    start = start if start is not None else JointState.at_rest(t_now, Q_READY)
    return plan_strike_motion(ARM, config, t_now_s=t_now, start=start, q_p0=q0, q_impact=qi,
                              q_p1=q1, t_strike_s=t_s, speed_m_s=speed)


def check_limits(m: StrikeMotion, dt: float = 0.001) -> None:
    """Dense check of the whole motion: positions, velocities, accelerations against the
    limits; jerk as finite differences of the acceleration (mean-value bound)."""
    ts = np.arange(m.t_begin_s, m.t_end_s + 0.05, dt)
    samples = [m.sample(t) for t in ts]
    q = np.array([s[0] for s in samples])
    dq = np.array([s[1] for s in samples])
    ddq = np.array([s[2] for s in samples])
    assert np.all(q >= LIM.q_min - 1e-9) and np.all(q <= LIM.q_max + 1e-9)
    assert np.all(np.abs(dq) <= LIM.dq_max * (1 + 1e-6))
    assert np.all(np.abs(ddq) <= LIM.ddq_max * (1 + 1e-6))
    jerk = np.diff(ddq, axis=0) / dt
    assert np.all(np.abs(jerk) <= LIM.dddq_max * (1 + 1e-3))
    # continuity across phase boundaries
    assert np.all(np.abs(np.diff(q, axis=0)) <= LIM.dq_max * dt * (1 + 1e-6) + 1e-12)
    assert np.all(np.abs(np.diff(dq, axis=0)) <= LIM.ddq_max * dt * (1 + 1e-6) + 1e-12)


def test_there_are_feasible_cases() -> None:
    assert len(valid_cases()) >= 5


@pytest.mark.parametrize("k,speed", [(0, 0.5), (1, 0.8), (2, 1.0), (3, 0.8), (4, 0.6)])
def test_racket_passes_the_impact_point_at_t_s_with_the_planned_speed(k: int,
                                                                      speed: float) -> None:
    if k >= len(valid_cases()):
        pytest.skip("case not feasible")
    contact, normal, _ = valid_cases()[k]
    t_s = 2.5
    m = plan(k, t_s=t_s, speed=speed)
    if isinstance(m, Refusal) and m.reason is RefusalReason.TOO_FAST:
        pytest.skip(m.detail)
    assert isinstance(m, StrikeMotion), m
    q, dq, _ = m.sample(t_s)
    st_ = ARM.racket_state(q, dq)
    assert np.linalg.norm(st_.position_m - contact) < 1e-3
    assert np.linalg.norm(st_.velocity_m_s) == pytest.approx(speed, rel=1e-3)
    assert float(st_.velocity_m_s @ m.direction) / speed > 0.9999
    # the closest approach to the impact point is within 1 ms of t_s
    ts = t_s + np.linspace(-0.005, 0.005, 1001)
    dist = [np.linalg.norm(ARM.fk(m.sample(t)[0]).position_m - contact) for t in ts]
    t_closest = ts[int(np.argmin(dist))]
    assert abs(t_closest - t_s) <= 1e-3
    assert min(dist) < 1e-3
    # the racket is at its fastest at the impact
    strike_t = np.linspace(m.t_strike_start_s, m.t_end_s, 200)
    speeds = [np.linalg.norm(ARM.racket_velocity(*m.sample(t)[:2])[0]) for t in strike_t]
    assert max(speeds) <= speed * (1 + 1e-3)


@pytest.mark.parametrize("k", [0, 2, 4])
def test_whole_motion_respects_every_limit(k: int) -> None:
    if k >= len(valid_cases()):
        pytest.skip("case not feasible")
    m = plan(k, speed=0.7)
    assert isinstance(m, StrikeMotion), m
    check_limits(m)


@pytest.mark.parametrize("k", [0, 1, 3])
def test_racket_stays_on_the_strike_line(k: int) -> None:
    if k >= len(valid_cases()):
        pytest.skip("case not feasible")
    contact, normal, _ = valid_cases()[k]
    m = plan(k, speed=0.8)
    assert isinstance(m, StrikeMotion), m
    assert m.line_deviation_m <= LINE_TOLERANCE_M
    worst = worst_n = 0.0
    for t in np.arange(m.t_strike_start_s, m.t_end_s, 0.001):
        pose = ARM.fk(m.sample(t)[0])
        r = pose.position_m - m.p0_m
        worst = max(worst, float(np.linalg.norm(r - (r @ m.direction) * m.direction)))
        worst_n = max(worst_n, math.acos(min(1.0, float(pose.normal @ m.normal))))
    assert worst <= LINE_TOLERANCE_M
    assert worst_n <= 1e-3
    # and the line is the planner's: through the impact contact point, along the normal
    r = contact - m.p0_m
    assert np.linalg.norm(r - (r @ m.direction) * m.direction) < 1e-6
    assert float(m.direction @ normal) > 0.9999
    assert np.linalg.norm(m.p1_m - m.p0_m) == pytest.approx(0.40, abs=1e-6)


def test_tau_logic_of_the_paper() -> None:
    lead = CFG.command_lead_s
    probe = plan(0, t_s=5.0)
    assert isinstance(probe, StrikeMotion)
    tau1 = probe.tau1_s
    assert tau1 == pytest.approx(probe.approach.duration_s + CFG.min_hold_s + probe.tau3_s)
    # feasible iff t_s - t_now > tau1 + lead
    late = plan(0, t_s=tau1 + lead - 0.01)
    assert isinstance(late, Refusal) and late.reason is RefusalReason.TOO_LATE
    assert "tau1" in late.detail
    m = plan(0, t_s=tau1 + lead + 0.3)
    assert isinstance(m, StrikeMotion)
    assert m.t_begin_s == pytest.approx(lead)
    assert m.tau2_s == pytest.approx(0.3, abs=1e-9)
    # wait tau2 where the arm is, then go to P0, hold the minimum, strike
    assert m.t_depart_s == pytest.approx(m.t_begin_s + m.tau2_s)
    assert m.phase(m.t_begin_s + 0.1) == "wait"
    np.testing.assert_array_equal(m.sample(m.t_begin_s + 0.1)[0], Q_READY)
    assert m.t_strike_start_s - m.t_arrive_p0_s == pytest.approx(CFG.min_hold_s)
    assert m.t_strike_start_s == pytest.approx(m.t_strike_s - m.tau3_s)
    assert m.phase(m.t_strike_s - 0.01) == "strike"
    # setpoints are the plan shifted by the command lead
    for t in (0.3, 0.8, m.t_strike_s - lead):
        for a, b in zip(m.setpoint(t), m.sample(t + lead)):
            np.testing.assert_array_equal(a, b)
    # the other order: go at once, wait at P0
    early = plan(0, t_s=tau1 + lead + 0.3,
                 config=StrikeTrajectoryConfig(wait_at_start=False))
    assert isinstance(early, StrikeMotion)
    assert early.t_depart_s == pytest.approx(lead)
    assert early.t_strike_start_s - early.t_arrive_p0_s == pytest.approx(CFG.min_hold_s + 0.3)


def test_moving_start_must_be_the_state_when_setpoints_act() -> None:
    dq = np.zeros(6)
    dq[0] = 0.5
    stale = JointState(t_s=0.0, q=Q_READY, dq=dq, ddq=np.zeros(6))
    r = plan(0, t_now=0.0, start=stale)
    assert isinstance(r, Refusal) and r.reason is RefusalReason.STALE_STATE
    fresh = JointState(t_s=CFG.command_lead_s, q=Q_READY, dq=dq, ddq=np.zeros(6))
    m = plan(0, t_now=0.0, start=fresh, t_s=3.0)
    assert isinstance(m, StrikeMotion), m
    assert m.t_depart_s == pytest.approx(fresh.t_s)  # a moving arm cannot wait
    np.testing.assert_allclose(m.sample(fresh.t_s)[1], dq, atol=1e-12)
    check_limits(m)


def test_strike_through_the_controller_hits_within_a_few_millimetres() -> None:
    ccfg = ControllerConfig()
    scfg = StrikeTrajectoryConfig(
        command_lead_s=ccfg.effective_delay_s + 0.5 / STREAM_RATE_HZ)
    contact, _, (q0, qi, q1) = valid_cases()[0]
    t_s = 2.0
    m = plan_strike_motion(ARM, scfg, t_now_s=0.0, start=JointState.at_rest(0.0, Q_READY),
                           q_p0=q0, q_impact=qi, q_p1=q1, t_strike_s=t_s, speed_m_s=0.8)
    assert isinstance(m, StrikeMotion), m
    ctl = ArmController(ccfg, Q_READY, ARM)
    t, dt = 0.0, 1.0 / STREAM_RATE_HZ
    while t < t_s - 1e-9:
        ctl.step(t)
        ctl.command(t, m.setpoint(t)[0])
        t += dt
    ctl.step(t_s)
    rs = ctl.racket_state()
    assert np.linalg.norm(rs.position_m - contact) < 3e-3
    assert np.linalg.norm(rs.velocity_m_s) == pytest.approx(0.8, rel=0.05)


def test_impossible_requests_are_refused_with_reasons() -> None:
    _, _, (q0, qi, q1) = valid_cases()[0]
    start = JointState.at_rest(0.0, Q_READY)

    def go(**kw: object) -> StrikeMotion | Refusal:
        args: dict = dict(t_now_s=0.0, start=start, q_p0=q0, q_impact=qi, q_p1=q1,
                          t_strike_s=3.0, speed_m_s=0.8)
        args.update(kw)
        return plan_strike_motion(ARM, CFG, **args)

    cases = {
        RefusalReason.INVALID_INPUT: [go(t_strike_s=math.nan), go(speed_m_s=-1.0),
                                      go(speed_m_s=math.inf), go(q_p0=[np.nan] * 6),
                                      go(q_p1=q1[:4]), go(q_p1=q0)],
        RefusalReason.TOO_LATE: [go(t_strike_s=-1.0), go(t_strike_s=0.1)],
        RefusalReason.TOO_FAST: [go(speed_m_s=5.0), go(speed_m_s=1e9)],
        RefusalReason.TOO_SLOW: [go(speed_m_s=0.01)],
        RefusalReason.JOINT_LIMIT: [go(q_impact=LIM.q_max + 0.1)],
        RefusalReason.INCONSISTENT: [go(q_impact=Q_READY)],
    }
    for reason, results in cases.items():
        for r in results:
            assert isinstance(r, Refusal), (reason, r)
            assert r.reason is reason, (reason, r)
            assert r.detail and not r


def test_stop_motion_brings_the_arm_to_rest_within_limits() -> None:
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(LIM.q_min + 0.5, LIM.q_max - 0.5)
        dq = rng.uniform(-0.9, 0.9, 6) * LIM.dq_max
        ddq = rng.uniform(-0.5, 0.5, 6) * LIM.ddq_max
        tr = stop_motion(JointState(1.0, q, dq, ddq), LIM)
        assert not isinstance(tr, Refusal)
        ts = np.arange(1.0, tr.t_end_s + 0.01, 0.001)
        s = [tr.sample(t) for t in ts]
        v = np.array([x[1] for x in s])
        a = np.array([x[2] for x in s])
        np.testing.assert_allclose(s[0][1], dq, atol=1e-12)
        assert np.all(np.abs(v) <= LIM.dq_max * (1 + 1e-6))
        assert np.all(np.abs(a) <= LIM.ddq_max * (1 + 1e-6))
        assert np.all(np.abs(np.diff(a, axis=0)) / 0.001 <= LIM.dddq_max * (1 + 1e-3))
        np.testing.assert_allclose(s[-1][1], 0.0, atol=1e-9)
        lo, hi = tr.position_extrema()
        assert np.all(lo <= q + 1e-12) and np.all(hi >= q - 1e-12)
    bad = stop_motion(JointState(0.0, np.full(6, np.nan), np.zeros(6), np.zeros(6)), LIM)
    assert isinstance(bad, Refusal) and bad.reason is RefusalReason.INVALID_INPUT


def test_strike_configurations_refuses_unreachable_lines() -> None:
    r = strike_configurations(ARM, impact_m=[1.5, 0.0, 0.2], normal=[0, 1, 0], q_near=Q_READY)
    assert isinstance(r, Refusal) and r.reason is RefusalReason.LINE_UNREACHABLE


def _mutate(v: np.ndarray, how: str, rng: np.random.Generator) -> np.ndarray | list:
    if how == "keep":
        return v
    if how == "nan":
        w = v.copy()
        w[rng.integers(6)] = np.nan
        return w
    if how == "noise":
        return v + rng.normal(0.0, 0.3, 6)
    if how == "limit":
        return LIM.q_max + 0.01
    if how == "short":
        return list(v[:3])
    return Q_READY.copy()


@settings(max_examples=60, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(k=st.integers(0, 20),
       hows=st.tuples(*[st.sampled_from(["keep"] * 5 + ["nan", "noise", "limit", "short",
                                                         "ready"])] * 3),
       t_now=st.one_of(st.floats(-2.0, 2.0), st.just(math.nan)),
       ahead=st.one_of(st.floats(-1.0, 4.0), st.just(math.inf), st.just(math.nan)),
       speed=st.one_of(st.floats(-1.0, 3.0), st.sampled_from([0.0, 1e9, math.nan])),
       moving=st.floats(0.0, 1.0), seed=st.integers(0, 2 ** 16))
def test_hostile_plans_give_a_refusal_or_a_motion_within_limits(
        k: int, hows: tuple[str, str, str], t_now: float, ahead: float, speed: float,
        moving: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    _, _, cfgs = valid_cases()[k % len(valid_cases())]
    q0, qi, q1 = (_mutate(c, h, rng) for c, h in zip(cfgs, hows))
    dq = np.zeros(6) if moving < 0.6 else rng.uniform(-0.5, 0.5, 6) * LIM.dq_max
    t_start = (t_now if math.isfinite(t_now) else 0.0) + CFG.command_lead_s
    start = JointState(t_start, Q_READY, dq, np.zeros(6))
    r = plan_strike_motion(ARM, CFG, t_now_s=t_now, start=start, q_p0=q0, q_impact=qi,
                           q_p1=q1, t_strike_s=t_now + ahead, speed_m_s=speed)
    if isinstance(r, Refusal):
        assert isinstance(r.reason, RefusalReason) and r.detail
        return
    assert math.isfinite(t_now) and math.isfinite(ahead) and 0.0 < speed < 3.0
    assert r.t_strike_s - r.t_now_s >= r.tau1_s + CFG.command_lead_s - 1e-9
    check_limits(r, dt=0.004)


@settings(max_examples=40, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(k=st.integers(0, 20), ahead=st.floats(1.0, 4.0), speed=st.floats(0.05, 1.2),
       moving=st.booleans(), wait_at_start=st.booleans(), seed=st.integers(0, 2 ** 16))
def test_random_plausible_plans_stay_within_limits(k: int, ahead: float, speed: float,
                                                  moving: bool, wait_at_start: bool,
                                                  seed: int) -> None:
    """Plans a planner could send (random strike case, time, speed, moving start): when a
    motion comes back it respects every limit and hits the impact point at t_s."""
    rng = np.random.default_rng(seed)
    contact, _, (q0, qi, q1) = valid_cases()[k % len(valid_cases())]
    cfg = StrikeTrajectoryConfig(wait_at_start=wait_at_start)
    dq = rng.uniform(-0.5, 0.5, 6) * LIM.dq_max if moving else np.zeros(6)
    start = JointState(cfg.command_lead_s, Q_READY, dq, np.zeros(6))
    r = plan_strike_motion(ARM, cfg, t_now_s=0.0, start=start, q_p0=q0, q_impact=qi, q_p1=q1,
                           t_strike_s=ahead, speed_m_s=speed)
    if isinstance(r, Refusal):
        assert r.reason in (RefusalReason.TOO_LATE, RefusalReason.TOO_FAST,
                            RefusalReason.TOO_SLOW, RefusalReason.JOINT_LIMIT), r
        return
    check_limits(r, dt=0.004)
    assert np.linalg.norm(ARM.fk(r.sample(ahead)[0]).position_m - contact) < 1e-3


def test_configs_come_from_toml_tables() -> None:
    import tomllib

    from swingstrike.arm.controller import ControllerConfig as CC
    c = StrikeTrajectoryConfig(**tomllib.loads("command_lead_s = 0.1\nwait_at_start = false\n"
                                               "min_hold_s = 0"))
    assert c.command_lead_s == 0.1 and c.wait_at_start is False and c.min_hold_s == 0.0
    cc = CC(**tomllib.loads("command_latency_s = 0.01\nservo_omega_rad_s = 80\n"))
    assert cc.effective_delay_s == pytest.approx(0.01 + 2 / 80)
    with pytest.raises(ValueError):
        StrikeTrajectoryConfig(limit_fraction=1.5)
    with pytest.raises(ValueError):
        CC(servo_rate_hz=0.0)
    with pytest.raises(TypeError):
        StrikeTrajectoryConfig(**{"lead": 0.1})
