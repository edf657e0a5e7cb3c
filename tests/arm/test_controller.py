"""Simulated arm controller: latency, lag, rejection, watchdog, limits, reach time."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swingstrike.tools.bench.arm import (
    STREAM_RATE_HZ,
    approach_motions,
    reach_time,
    ready_configuration,
    stream,
)
from swingstrike.arm.controller import ArmController, ArmState, ControllerConfig
from swingstrike.arm.puma560 import Puma560

ARM = Puma560()
LIM = ARM.limits
Q0 = ready_configuration(ARM)


def within_limits(s: ArmState, rel: float = 1e-9) -> bool:
    return bool(np.all(s.q >= LIM.q_min - 1e-12) and np.all(s.q <= LIM.q_max + 1e-12)
                and np.all(np.abs(s.dq) <= LIM.dq_max * (1 + rel))
                and np.all(np.abs(s.ddq) <= LIM.ddq_max * (1 + rel)))


def test_setpoint_takes_effect_after_the_latency() -> None:
    cfg = ControllerConfig(command_latency_s=0.1)
    ctl = ArmController(cfg, Q0, ARM)
    target = Q0 + 0.05
    assert ctl.command(0.0, target)
    s = ctl.step(0.099)
    np.testing.assert_array_equal(s.q, Q0)
    assert s.mode == "idle"
    s = ctl.step(0.2)
    assert s.mode == "tracking" and np.all(s.q > Q0 + 1e-3)


def test_ramp_tracking_lag_is_two_over_omega() -> None:
    cfg = ControllerConfig(command_latency_s=0.0, servo_omega_rad_s=40.0)
    ctl = ArmController(cfg, Q0, ARM)
    # 0.3 rad/s on every joint, towards the middle of its range (no limit is reached)
    rate = 0.3 * np.sign(0.5 * (LIM.q_min + LIM.q_max) - Q0)
    t = 0.0
    while t < 1.0:
        ctl.step(t)
        ctl.command(t, Q0 + rate * t)
        t += 0.001
    s = ctl.state
    lag_s = (Q0 + rate * s.t_s - s.q) / rate
    np.testing.assert_allclose(lag_s, cfg.servo_lag_s, atol=2e-3)


def test_bad_setpoints_are_rejected_and_the_reference_held() -> None:
    ctl = ArmController(ControllerConfig(command_latency_s=0.0), Q0, ARM)
    assert ctl.command(0.0, Q0 + 0.02)
    nan_q = Q0.copy()
    nan_q[2] = np.nan
    assert not ctl.command(0.01, nan_q)
    assert not ctl.command(0.02, np.full(6, np.inf))
    assert not ctl.command(0.03, Q0[:5])
    assert not ctl.command(math.nan, Q0)
    assert ctl.command(0.04, Q0 + 0.02)
    assert not ctl.command(0.035, Q0)  # earlier than the previous one
    s = ctl.step(0.09)
    assert s.setpoints_rejected == 5 and s.setpoints_accepted == 2
    assert "earlier" in ctl.last_rejection
    assert np.all(np.isfinite(s.q)) and np.all(s.q > Q0)


def test_out_of_range_setpoints_are_clamped_into_the_limits() -> None:
    ctl = ArmController(ControllerConfig(command_latency_s=0.0, watchdog_timeout_s=100.0), Q0,
                        ARM)
    ctl.command(0.0, np.full(6, 1e6))
    s = ctl.step(5.0)
    np.testing.assert_allclose(s.q, LIM.q_max, atol=1e-6)
    assert within_limits(s)


def _stream_fast_ramp(ctl: ArmController, until_s: float) -> None:
    """Stream a 2 rad/s ramp on joint 1 at 250 Hz from t = 0 to ``until_s``."""
    t = 0.0
    while t < until_s:
        ctl.step(t)
        ctl.command(t, Q0 + np.array([2.0 * t, 0, 0, 0, 0, 0]))
        t += 0.004


def test_watchdog_brakes_to_a_hold_within_limits() -> None:
    cfg = ControllerConfig(command_latency_s=0.02, watchdog_timeout_s=0.05)
    ctl = ArmController(cfg, Q0, ARM)
    _stream_fast_ramp(ctl, 0.5)   # then stop sending
    moving = ctl.step(0.52)
    assert moving.mode == "tracking" and abs(moving.dq[0]) > 1.0
    states = [ctl.step(0.52 + 0.002 * k) for k in range(1, 400)]
    assert all(within_limits(s) for s in states)
    tripped = [s for s in states if s.watchdog]
    assert tripped, "watchdog never fired"
    assert tripped[0].t_s <= 0.496 + 0.02 + 0.05 + 0.01
    final = states[-1]
    assert final.watchdog and np.all(final.dq == 0.0)
    # braking at up to A from ~2 rad/s takes ~2 / 12 s: the hold came well before the end
    at_rest = [s.t_s for s in states if s.watchdog and np.all(s.dq == 0.0)]
    assert at_rest[0] - tripped[0].t_s < LIM.dq_max[0] / LIM.ddq_max[0] + 0.05
    held = final.q.copy()
    np.testing.assert_array_equal(ctl.step(3.0).q, held)
    # fresh setpoints resume tracking
    ctl.command(3.0, held + 0.01)
    s = ctl.step(3.0 + 0.02 + 0.03)
    assert s.mode == "tracking" and not s.watchdog and np.all(s.q > held)


def test_full_speed_at_a_position_limit_stops_inside_it() -> None:
    q = Q0.copy()
    q[0] = LIM.q_max[0] - 1.0
    ctl = ArmController(ControllerConfig(command_latency_s=0.0), q, ARM)
    t = 0.0
    states = []
    while t < 2.0:  # a setpoint racing past the limit at 10 rad/s
        states.append(ctl.step(t))
        ctl.command(t, q + np.array([10.0 * t, 0, 0, 0, 0, 0]))
        t += 0.002
    assert all(within_limits(s) for s in states)
    assert max(s.q[0] for s in states) <= LIM.q_max[0]
    assert max(abs(s.dq[0]) for s in states) > 0.9 * LIM.dq_max[0]


hostile_q = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=6,
             max_size=6),
    st.lists(st.floats(-20.0, 20.0), min_size=6, max_size=6),
    st.lists(st.floats(-1e300, 1e300), min_size=0, max_size=8),
    st.just(list(Q0 + 3.0)),
    st.just(list(Q0 - 3.0)),
)
actions = st.lists(
    st.tuples(st.sampled_from(["cmd", "step", "both"]),
              st.one_of(st.floats(-0.05, 0.3), st.just(0.0), st.floats(0.0, 2.0),
                        st.just(math.nan)),
              hostile_q),
    min_size=1, max_size=40)


@settings(max_examples=150, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(actions=actions, latency=st.floats(0.0, 0.3), omega=st.floats(5.0, 400.0))
def test_no_input_drives_the_arm_past_its_limits(actions: list, latency: float,
                                                 omega: float) -> None:
    ctl = ArmController(ControllerConfig(command_latency_s=latency, servo_omega_rad_s=omega,
                                         watchdog_timeout_s=0.08), Q0, ARM)
    t_cmd = 0.0
    t_step = 0.0
    prev = ctl.state
    for kind, dt, q in actions:
        if kind in ("cmd", "both"):
            t_cmd = t_cmd + dt if math.isfinite(dt) else dt
            ctl.command(t_cmd, q)
            if not math.isfinite(t_cmd):
                t_cmd = 0.0
        if kind in ("step", "both") and math.isfinite(dt):
            t_step += abs(dt)
            s = ctl.step(t_step)
            assert within_limits(s), s
            # consistency: the position change is bounded by the speed limit
            assert np.all(np.abs(s.q - prev.q) <= LIM.dq_max * (s.t_s - prev.t_s) + 1e-9)
            prev = s


def test_a_strike_streamed_through_the_controller_stays_within_limits() -> None:
    ccfg = ControllerConfig()
    motion = approach_motions(ARM, ccfg)[0]
    ctl = ArmController(ccfg, Q0, ARM)
    states = stream(ctl, lambda t: motion.setpoint(t)[0], 0.0, motion.t_end_s + 0.5)
    assert all(within_limits(s) for s in states)
    assert states[-1].setpoints_rejected == 0


def test_reaching_a_new_point_takes_about_the_papers_074_s() -> None:
    """From the ready pose to P0 of strikes over ball 1's region (normal +y), setpoints
    streamed at 250 Hz with the controller's default latency and servo: the time from the
    decision until the racket is within 1 mm of P0 and at rest. Paper: 0.74 s minimum."""
    ccfg = ControllerConfig()
    motions = approach_motions(ARM, ccfg)
    assert len(motions) >= 6
    times = np.array([reach_time(ARM, ccfg, Q0, m) for m in motions[::2]])
    assert np.all(np.isfinite(times))
    assert 0.6 <= float(np.median(times)) <= 0.9
    assert float(np.min(times)) >= 0.5
    # the delay part alone: latency + servo lag = 0.27 s
    assert ccfg.effective_delay_s == pytest.approx(0.27)
    assert STREAM_RATE_HZ == 250.0


def test_motion_count_moves_only_with_the_joints() -> None:
    """The 1 kHz physics keeps the racket's pose while ``motion_count`` stands still: it
    must stand still exactly while q and dq do, and ``advance`` must match ``step``."""
    cfg = ControllerConfig(command_latency_s=0.05)
    a, b = ArmController(cfg, Q0, ARM), ArmController(cfg, Q0, ARM)
    t, last_q, last_count = 0.0, Q0.copy(), a.motion_count
    target = Q0 + 0.02
    for k in range(1, 1200):
        t = k * 1e-3
        if k % 10 == 0 and k < 600:
            for ctl in (a, b):
                assert ctl.command(t, target if k < 300 else Q0)
        a.advance(t)
        s = b.step(t)
        st_a = a.state
        np.testing.assert_array_equal(st_a.q, s.q)
        np.testing.assert_array_equal(st_a.dq, s.dq)
        moved = not np.array_equal(st_a.q, last_q)
        if moved:
            assert a.motion_count > last_count
        elif a.motion_count == last_count:
            assert not moved
        last_q, last_count = st_a.q, a.motion_count
    # held still at the end (watchdog stop): the count no longer moves
    a.advance(t + 1.0)
    count = a.motion_count
    a.advance(t + 2.0)
    assert a.motion_count == count


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), jump_rad=st.floats(0.01, 4.0))
def test_compiled_servo_step_matches_the_numpy_reference_to_the_bit(seed: int,
                                                                     jump_rad: float) -> None:
    """The compiled servo step (swingstrike.arm.kernels) and the numpy reference give the
    same joint states to the bit: tracking, saturated speed and acceleration, braking at
    the position limits (targets beyond them), the watchdog's brake and settling."""
    rng = np.random.default_rng(seed)
    cfg = ControllerConfig(command_latency_s=0.02, watchdog_timeout_s=0.05)
    fast = ArmController(cfg, Q0, ARM, compiled=True)
    ref = ArmController(cfg, Q0, ARM, compiled=False)
    t = 0.0
    moved = 0
    for burst in range(4):
        target = Q0 + rng.uniform(-jump_rad, jump_rad, 6)     # often past a limit
        for k in range(40):                                    # a 4 ms setpoint stream
            t += 4e-3
            for ctl in (fast, ref):
                ctl.command(t, target)
                ctl.advance(t)
            a, b = fast.state, ref.state
            np.testing.assert_array_equal(a.q, b.q)
            np.testing.assert_array_equal(a.dq, b.dq)
            np.testing.assert_array_equal(a.ddq, b.ddq)
            assert a.mode == b.mode
        t_end = t + 0.4                                        # silence: the watchdog brakes
        while t < t_end:
            t += 1e-3
            fast.advance(t)
            ref.advance(t)
        a, b = fast.state, ref.state
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.dq, b.dq)
        assert a.mode == b.mode == "watchdog"
        moved = fast.motion_count
    assert moved == ref.motion_count and moved > 100


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "numpy"])
def test_the_at_rest_shortcut_agrees_with_looking_at_the_joints(compiled: bool) -> None:
    """``_at_rest`` skips looking at the joints after a servo step that did not settle;
    over moves, holds, identical hold setpoints, the watchdog's brake and a new move after
    it, its answer must be what looking gives."""
    cfg = ControllerConfig(command_latency_s=0.02, watchdog_timeout_s=0.05)
    ctl = ArmController(cfg, Q0, ARM, compiled=compiled)
    answers = {True: 0, False: 0}
    t = 0.0
    plan = [(Q0 + 0.05, 300), (Q0 + 0.05, 300), (None, 400), (Q0 - 0.03, 300)]
    for target, steps in plan:
        for k in range(steps):
            t += 1e-3
            if target is not None and k % 10 == 0:
                assert ctl.command(t, target)
            ctl.advance(t)
            looked = (not (ctl._dq.any() or ctl._ddq.any())
                      and (ctl._mode != "tracking" or not (ctl._ref != ctl._q).any()))
            assert ctl._at_rest() == looked, (t, ctl._mode)
            answers[looked] += 1
    assert answers[True] > 50 and answers[False] > 50     # both answers were checked


def test_hold_drops_the_setpoints_in_flight_and_brakes_to_a_stop() -> None:
    cfg = ControllerConfig(command_latency_s=0.02, watchdog_timeout_s=10.0)
    ctl = ArmController(cfg, Q0, ARM)
    _stream_fast_ramp(ctl, 0.5)
    assert abs(ctl.step(0.5).dq[0]) > 1.0
    ctl.hold()
    states = [ctl.step(0.5 + 0.002 * k) for k in range(1, 200)]
    assert all(within_limits(s) for s in states) and all(s.watchdog for s in states)
    final = states[-1]
    assert np.all(final.dq == 0.0)
    # the setpoints sent before the hold never take effect: the arm stays where it stopped
    np.testing.assert_array_equal(ctl.step(2.0).q, final.q)
    assert ctl.command(2.0, final.q + 0.01)          # a fresh setpoint resumes tracking
    assert ctl.step(2.1).mode == "tracking"
