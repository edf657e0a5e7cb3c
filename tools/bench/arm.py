"""Arm figures: IK/FK/planning times, reach time, coverage (python -m swingstrike.tools.bench.arm)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from swingstrike.arm.controller import ArmController, ArmState, ControllerConfig
from swingstrike.arm.stand_arm import NOMINAL_SEED as STAND_NOMINAL_SEED
from swingstrike.arm.stand_arm import ready_configuration
from swingstrike.stand import packaged_stand
from swingstrike.arm.puma560 import FloatArray, IkFailure, Puma560
from swingstrike.arm.joint_motion import JointState
from swingstrike.arm.strike_trajectory import (
    StrikeMotion,
    StrikeTrajectoryConfig,
    plan_strike_motion,
    strike_configurations,
)
from swingstrike.refusal import Refusal

# The strikes are those of the packaged stand's ball 1, from the stand's ready pose.
BALL1_REST_M = np.array(packaged_stand().balls[0].rest_position_m)
BALL_RADIUS_M = packaged_stand().balls[0].radius_m
STRING_LENGTH_M = packaged_stand().string_length_m
NOMINAL_SEED = np.array(STAND_NOMINAL_SEED)
STREAM_RATE_HZ = 250.0


@dataclass(frozen=True, eq=False)
class StrikeCase:
    """A strike of the benchmark set: racket contact point at impact (stand frame, m), unit
    plate normal (= strike direction), the ball centre it corresponds to."""

    contact_m: FloatArray
    normal: FloatArray
    ball_m: FloatArray


def tangent_normal(dx: float, dy: float, azimuth_rad: float) -> tuple[FloatArray, FloatArray]:
    """Ball 1's centre at deflection (dx, dy) on its sphere (l = 2.20 m) and the unit normal
    of azimuth ``azimuth_rad`` from +y towards +x made tangent to the sphere (paper
    section 6: nx dx + ny dy + nz sqrt(l^2 - dx^2 - dy^2) = 0)."""
    z = math.sqrt(STRING_LENGTH_M ** 2 - dx * dx - dy * dy)
    string = np.array([dx, dy, -z]) / STRING_LENGTH_M
    h = np.array([math.sin(azimuth_rad), math.cos(azimuth_rad), 0.0])
    n = h - float(h @ string) * string
    n /= np.linalg.norm(n)
    ball = BALL1_REST_M + np.array([dx, dy, STRING_LENGTH_M - z])
    return ball, n


def strike_cases(radius_m: float = 0.20, n_grid: int = 5,
                 azimuths_deg: tuple[float, ...] = (0.0,)) -> Iterator[StrikeCase]:
    """Impacts on a grid over the disc of ``radius_m`` around ball 1's rest position, for
    each normal azimuth (0 = +y, operation 1's direction; 90 = +x, towards ball 2)."""
    for dx in np.linspace(-radius_m, radius_m, n_grid):
        for dy in np.linspace(-radius_m, radius_m, n_grid):
            if dx * dx + dy * dy > radius_m * radius_m + 1e-12:
                continue
            for az in azimuths_deg:
                ball, n = tangent_normal(float(dx), float(dy), math.radians(az))
                yield StrikeCase(contact_m=ball - BALL_RADIUS_M * n, normal=n, ball_m=ball)


def stream(controller: ArmController, setpoint: Callable[[float], FloatArray], t0_s: float,
           t1_s: float, rate_hz: float = STREAM_RATE_HZ) -> list[ArmState]:
    """Play a sequencer: at each tick t in [t0, t1) step the controller to t, then send
    setpoint(t). Returns the states seen at the ticks."""
    states = []
    n = int(math.floor((t1_s - t0_s) * rate_hz + 1e-9))
    for k in range(n + 1):
        t = t0_s + k / rate_hz
        states.append(controller.step(t))
        controller.command(t, setpoint(t))
    return states


def reach_time(arm: Puma560, controller_config: ControllerConfig, q_from: FloatArray,
               motion: StrikeMotion, tolerance_m: float = 1e-3) -> float:
    """Time from the decision (t = 0) until the racket is, through the controller, within
    ``tolerance_m`` of P0 with joint speeds below 0.01 rad/s; motion must depart at once."""
    ctl = ArmController(controller_config, q_from, arm)
    dt = 1.0 / STREAM_RATE_HZ
    t = 0.0
    horizon = motion.t_arrive_p0_s + 2.0
    while t < horizon:
        st = ctl.step(t)
        if t > 0.0:
            pos = arm.fk(st.q).position_m
            if (np.linalg.norm(pos - motion.p0_m) < tolerance_m
                    and np.max(np.abs(st.dq)) < 0.01):
                return t
        ctl.command(t, motion.setpoint(t)[0])
        t += dt
    return math.inf


def approach_motions(arm: Puma560, controller_config: ControllerConfig,
                     azimuths_deg: tuple[float, ...] = (0.0,),
                     speed_m_s: float = 0.8) -> list[StrikeMotion]:
    """Strike motions from the ready pose, leaving at once (waiting at P0), for the
    benchmark strike cases that are feasible."""
    q_ready = ready_configuration(arm)
    cfg = StrikeTrajectoryConfig(
        command_lead_s=controller_config.effective_delay_s + 0.5 / STREAM_RATE_HZ,
        wait_at_start=False)
    out = []
    for case in strike_cases(azimuths_deg=azimuths_deg):
        cfgs = strike_configurations(arm, impact_m=case.contact_m, normal=case.normal,
                                     q_near=q_ready)
        if isinstance(cfgs, Refusal):
            continue
        m = plan_strike_motion(arm, cfg, t_now_s=0.0, start=JointState.at_rest(0.0, q_ready),
                               q_p0=cfgs[0], q_impact=cfgs[1], q_p1=cfgs[2], t_strike_s=3.0,
                               speed_m_s=speed_m_s)
        if not isinstance(m, Refusal):
            out.append(m)
    return out


def coverage(arm: Puma560, radius_m: float, azimuths_deg: tuple[float, ...],
             speed_m_s: float = 0.8) -> tuple[float, float]:
    """(share of impact points the racket reaches, share with the whole 40 cm stroke
    plannable at ``speed_m_s``) over the benchmark grid."""
    q_ready = ready_configuration(arm)
    n = hit = full = 0
    cfg = StrikeTrajectoryConfig()
    for case in strike_cases(radius_m, 7, azimuths_deg):
        n += 1
        if isinstance(arm.ik(case.contact_m, case.normal, q_ready), IkFailure):
            continue
        hit += 1
        cfgs = strike_configurations(arm, impact_m=case.contact_m, normal=case.normal,
                                     q_near=q_ready)
        if isinstance(cfgs, Refusal):
            continue
        m = plan_strike_motion(arm, cfg, t_now_s=0.0, start=JointState.at_rest(0.0, q_ready),
                               q_p0=cfgs[0], q_impact=cfgs[1], q_p1=cfgs[2], t_strike_s=5.0,
                               speed_m_s=speed_m_s)
        full += not isinstance(m, Refusal)
    return hit / n, full / n


def max_strike_speed(arm: Puma560, case: StrikeCase, q_near: FloatArray,
                     steps: int = 7) -> tuple[float, float]:
    """(largest plannable racket speed at impact (m/s), its P0 -> P1 duration (s)) for a
    40 cm strike through ``case``, by bisection on [0.2, 2.5] m/s; (0, nan) if none."""
    cfgs = strike_configurations(arm, impact_m=case.contact_m, normal=case.normal,
                                 q_near=q_near)
    if isinstance(cfgs, Refusal):
        return 0.0, math.nan
    cfg = StrikeTrajectoryConfig()
    start = JointState.at_rest(0.0, q_near)

    def attempt(v: float) -> StrikeMotion | Refusal:
        return plan_strike_motion(arm, cfg, t_now_s=0.0, start=start, q_p0=cfgs[0],
                                  q_impact=cfgs[1], q_p1=cfgs[2], t_strike_s=5.0, speed_m_s=v)

    lo, hi = 0.2, 2.5
    best = attempt(lo)
    if isinstance(best, Refusal):
        return 0.0, math.nan
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        m = attempt(mid)
        if isinstance(m, Refusal):
            hi = mid
        else:
            lo, best = mid, m
    return lo, best.t_end_s - best.t_strike_start_s


def impact_through_controller(arm: Puma560, controller_config: ControllerConfig,
                              motion: StrikeMotion, q_from: FloatArray) -> tuple[float, float]:
    """(racket distance from the planned impact point at t_s (m), racket speed / planned
    speed) when ``motion`` (planned with lead = effective delay + half a 250 Hz period) is
    streamed through the simulated controller."""
    ctl = ArmController(controller_config, q_from, arm)
    dt = 1.0 / STREAM_RATE_HZ
    t = 0.0
    while t < motion.t_strike_s - 1e-9:
        ctl.step(t)
        ctl.command(t, motion.setpoint(t)[0])
        t += dt
    ctl.step(motion.t_strike_s)
    rs = ctl.racket_state()
    return (float(np.linalg.norm(rs.position_m - motion.impact_m)),
            float(np.linalg.norm(rs.velocity_m_s)) / motion.speed_m_s)


def _timed(fn: Callable[[], object], repeat: int) -> FloatArray:
    out = np.empty(repeat)
    for k in range(repeat):
        t0 = time.perf_counter()
        fn()
        out[k] = time.perf_counter() - t0
    return out


def bench_arm(repeat: int = 200, seed: int = 0) -> dict[str, float]:
    """Figures of the arm code on this machine (times in microseconds or milliseconds,
    reach times in seconds)."""
    arm = Puma560()
    rng = np.random.default_rng(seed)
    lim = arm.limits
    qs = rng.uniform(lim.q_min, lim.q_max, size=(repeat, 6))
    fk_t = np.array([_timed(lambda q=q: arm.fk(q), 1)[0] for q in qs])
    jac_t = np.array([_timed(lambda q=q: arm.jacobian(q), 1)[0] for q in qs])
    q_ready = ready_configuration(arm)
    cases = list(strike_cases(0.25, 7, (0.0, 45.0, 90.0)))
    ik_t = []
    ik_ok = 0
    for k in range(repeat):
        case = cases[k % len(cases)]
        t0 = time.perf_counter()
        sol = arm.ik(case.contact_m, case.normal, q_ready)
        ik_t.append(time.perf_counter() - t0)
        ik_ok += not isinstance(sol, IkFailure)
    ik_arr = np.array(ik_t)
    dls_t = []
    for q in qs[:50]:
        pose = arm.fk(q)
        t0 = time.perf_counter()
        arm.ik_dls(pose.position_m + np.array([0.005, 0.0, 0.0]), pose.normal, q)
        dls_t.append(time.perf_counter() - t0)
    ccfg = ControllerConfig()
    scfg = StrikeTrajectoryConfig(command_lead_s=ccfg.effective_delay_s + 0.5 / STREAM_RATE_HZ)
    plan_t = []
    for case in list(strike_cases(0.2, 5, (0.0,)))[:12]:
        cfgs = strike_configurations(arm, impact_m=case.contact_m, normal=case.normal,
                                     q_near=q_ready)
        if isinstance(cfgs, Refusal):
            continue
        t0 = time.perf_counter()
        plan_strike_motion(arm, scfg, t_now_s=0.0, start=JointState.at_rest(0.0, q_ready),
                           q_p0=cfgs[0], q_impact=cfgs[1], q_p1=cfgs[2], t_strike_s=3.0,
                           speed_m_s=0.8)
        plan_t.append(time.perf_counter() - t0)
    motions = approach_motions(arm, ccfg)
    reach = np.array([reach_time(arm, ccfg, q_ready, m) for m in motions])
    traj = np.array([m.approach.duration_s for m in motions])
    tau3 = np.array([m.tau3_s for m in motions])
    hits = np.array([impact_through_controller(arm, ccfg, m, q_ready) for m in motions])
    speeds = [max_strike_speed(arm, c, q_ready) for c in strike_cases(0.2, 3, (0.0, 90.0))]
    v_ok = np.array([v for v, _ in speeds if v > 0.0])
    stroke_t = np.array([d for v, d in speeds if v > 0.0])
    cov_y = coverage(arm, 0.25, (-30.0, 0.0, 30.0))
    cov_x = coverage(arm, 0.20, (70.0, 90.0, 110.0))
    return {
        "fk_us_median": float(np.median(fk_t) * 1e6),
        "jacobian_us_median": float(np.median(jac_t) * 1e6),
        "ik_closed_form_us_median": float(np.median(ik_arr) * 1e6),
        "ik_closed_form_us_p99": float(np.percentile(ik_arr, 99) * 1e6),
        "ik_success_share": ik_ok / repeat,
        "ik_dls_5mm_us_median": float(np.median(dls_t) * 1e6),
        "plan_strike_ms_median": float(np.median(plan_t) * 1e3),
        "plan_strike_ms_max": float(np.max(plan_t) * 1e3),
        "approach_trajectory_s_median": float(np.median(traj)),
        "reach_new_point_s_min": float(np.min(reach)),
        "reach_new_point_s_median": float(np.median(reach)),
        "reach_new_point_s_max": float(np.max(reach)),
        "p0_to_impact_at_0.8m_s_s_median": float(np.median(tau3)),
        "impact_error_via_controller_mm_median": float(np.median(hits[:, 0]) * 1e3),
        "impact_error_via_controller_mm_max": float(np.max(hits[:, 0]) * 1e3),
        "impact_speed_ratio_via_controller_min": float(np.min(hits[:, 1])),
        "impact_speed_ratio_via_controller_max": float(np.max(hits[:, 1])),
        "max_strike_speed_m_s_min": float(np.min(v_ok)),
        "max_strike_speed_m_s_median": float(np.median(v_ok)),
        "max_strike_speed_m_s_max": float(np.max(v_ok)),
        "p0_to_p1_at_max_speed_s_median": float(np.median(stroke_t)),
        "coverage_impact_y30": cov_y[0],
        "coverage_stroke_y30": cov_y[1],
        "coverage_impact_x20": cov_x[0],
        "coverage_stroke_x20": cov_x[1],
    }


def main() -> None:
    """Print ``bench_arm()``."""
    for key, value in bench_arm().items():
        print(f"{key:36s} {value:12.4f}")


if __name__ == "__main__":
    main()
