"""PUMA-560 model: FK against an independent DH chain, Jacobian, IK, limits, configuration."""

from __future__ import annotations

import math
from dataclasses import replace
import tomllib

import numpy as np
import pytest

from swingstrike.tools.bench.arm import strike_cases
from swingstrike.arm.puma560 import (
    IkFailure,
    IkFailureReason,
    IkSolution,
    Puma560,
    dh_forward_kinematics,
)
from swingstrike.arm.puma560_config import (
    ArmBase,
    IkConfig,
    JointLimits,
    Puma560Config,
    config_to_dict,
)

from swingstrike.stand import packaged_stand

DEG = math.pi / 180.0
RACKET = packaged_stand().racket
SEED = np.array([0.0, 0.6, -2.3, 0.0, -0.6, 0.0])


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    m = np.eye(4)
    if axis == "x":
        m[1:3, 1:3] = [[c, -s], [s, c]]
    elif axis == "y":
        m[0, 0], m[0, 2], m[2, 0], m[2, 2] = c, s, -s, c
    else:
        m[0:2, 0:2] = [[c, -s], [s, c]]
    return m


def _trans(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def reference_fk(q: np.ndarray, tool_m: float, tilt_rad: float) -> np.ndarray:
    """Corke's p560 standard DH from elementary transforms, written out here (independent
    of the package): A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i), tool Tz(t) Ry(tilt)."""
    a = [0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0]
    d = [0.0, 0.0, 0.15005, 0.4318, 0.0, 0.0]
    alpha = [math.pi / 2, 0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, 0.0]
    t = np.eye(4)
    for i in range(6):
        t = t @ _rot("z", q[i]) @ _trans(0, 0, d[i]) @ _trans(a[i], 0, 0) @ _rot("x", alpha[i])
    return t @ _trans(0, 0, tool_m) @ _rot("y", tilt_rad)


@pytest.fixture(scope="module")
def arm() -> Puma560:
    return Puma560()


def random_q(rng: np.random.Generator, arm: Puma560, n: int) -> np.ndarray:
    return rng.uniform(arm.limits.q_min, arm.limits.q_max, size=(n, 6))


def test_corke_zero_pose_wrist_position() -> None:
    """Corke's p560 at qz has its wrist centre at (0.4521, -0.15005, 0.4318) m."""
    t = dh_forward_kinematics(np.zeros(6))
    np.testing.assert_allclose(t[:3, 3], [0.4521, -0.15005, 0.4318], atol=1e-12)


@pytest.mark.parametrize("tilt", [0.0, 0.5236, -1.0])
def test_fk_equals_independent_dh(tilt: float) -> None:
    arm = Puma560(Puma560Config(racket=replace(RACKET, tool_offset_m=0.12, normal_tilt_rad=tilt)))
    rng = np.random.default_rng(1)
    for q in random_q(rng, arm, 200):
        ref = reference_fk(q, 0.12, tilt)
        pose = arm.fk(q, "base")
        np.testing.assert_allclose(pose.position_m, ref[:3, 3], atol=1e-12)
        np.testing.assert_allclose(pose.rotation, ref[:3, :3], atol=1e-12)
        np.testing.assert_allclose(pose.normal, ref[:3, 2], atol=1e-12)
        pkg = dh_forward_kinematics(q, 0.12, tilt)
        np.testing.assert_allclose(pkg, ref, atol=1e-12)


def test_stand_frame_is_base_placed_by_yaw_and_position(arm: Puma560) -> None:
    base = arm.config.base
    c, s = math.cos(base.yaw_rad), math.sin(base.yaw_rad)
    r = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    rng = np.random.default_rng(2)
    for q in random_q(rng, arm, 20):
        pb, ps = arm.fk(q, "base"), arm.fk(q, "stand")
        np.testing.assert_allclose(ps.position_m, r @ pb.position_m + np.array(base.position_m),
                                   atol=1e-12)
        np.testing.assert_allclose(ps.rotation, r @ pb.rotation, atol=1e-12)
        np.testing.assert_allclose(arm.stand_to_base_point(ps.position_m), pb.position_m,
                                   atol=1e-12)


def test_jacobian_and_racket_velocity_match_finite_differences(arm: Puma560) -> None:
    rng = np.random.default_rng(3)
    h = 1e-6
    for q in random_q(rng, arm, 20):
        dq = rng.normal(size=6)
        v, w = arm.racket_velocity(q, dq)
        p_plus, p_minus = arm.fk(q + h * dq), arm.fk(q - h * dq)
        np.testing.assert_allclose(v, (p_plus.position_m - p_minus.position_m) / (2 * h),
                                   atol=1e-6)
        r_dot = (p_plus.rotation - p_minus.rotation) / (2 * h)
        w_hat = r_dot @ arm.fk(q).rotation.T
        np.testing.assert_allclose(w, [w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]], atol=1e-6)
        st = arm.racket_state(q, dq)
        np.testing.assert_allclose(st.velocity_m_s, v)


def test_ik_round_trip_returns_the_seeded_configuration(arm: Puma560) -> None:
    rng = np.random.default_rng(4)
    checked = 0
    for q in random_q(rng, arm, 300):
        if not arm.within_limits(q, 0.02) or arm.task_sigma_min(q) < 0.04:
            continue
        pose = arm.fk(q)
        seed = q + rng.normal(0, 0.02, 6)
        sol = arm.ik(pose.position_m, pose.normal, seed)
        assert isinstance(sol, IkSolution), sol
        got = arm.fk(sol.q)
        assert np.linalg.norm(got.position_m - pose.position_m) < 1e-6
        assert math.acos(min(1.0, float(got.normal @ pose.normal))) < 1e-5
        # q itself solves the target, so the answer is at least as near the seed (in the
        # slowest joint's time) - the roll about the normal is free, it need not equal q
        t_sol = np.max(np.abs(sol.q - seed) / arm.limits.dq_max)
        t_q = np.max(np.abs(q - seed) / arm.limits.dq_max)
        assert t_sol <= t_q + 1e-3
        assert np.max(np.abs(sol.q - q)) < 0.3
        assert arm.within_limits(sol.q)
        checked += 1
    assert checked > 60


def test_ik_picks_the_nearest_of_several_branches(arm: Puma560) -> None:
    """Two valid branches for the same racket pose: the answer follows the seed, and is
    never farther (in joint time) than the other branch."""
    cases = list(strike_cases(0.2, 5, (0.0,)))
    found = 0
    for case in cases:
        a = arm.ik(case.contact_m, case.normal, SEED)
        if isinstance(a, IkFailure):
            continue
        flipped = a.q.copy()
        flipped[3] += math.pi
        flipped[4] = -flipped[4]
        b = arm.ik(case.contact_m, case.normal, flipped)
        if isinstance(b, IkFailure) or np.max(np.abs(b.q - a.q)) < 0.5:
            continue
        found += 1
        for seed, mine, other in ((a.q, a, b), (b.q, b, a)):
            again = arm.ik(case.contact_m, case.normal, seed + 0.01)
            assert isinstance(again, IkSolution)
            np.testing.assert_allclose(again.q, mine.q, atol=0.05)
            t_mine = np.max(np.abs(again.q - seed) / arm.limits.dq_max)
            t_other = np.max(np.abs(other.q - seed) / arm.limits.dq_max)
            assert t_mine <= t_other
    assert found >= 3


def test_dls_agrees_with_closed_form(arm: Puma560) -> None:
    for case in list(strike_cases(0.2, 3, (0.0, 90.0))):
        cf = arm.ik(case.contact_m, case.normal, SEED)
        if isinstance(cf, IkFailure):
            continue
        dls = arm.ik_dls(case.contact_m, case.normal, cf.q + 0.03)
        assert isinstance(dls, IkSolution), dls
        pose = arm.fk(dls.q)
        assert np.linalg.norm(pose.position_m - case.contact_m) < 1e-6
        assert float(pose.normal @ case.normal) > math.cos(1e-5)


def test_ik_failure_reasons() -> None:
    arm = Puma560()
    far = arm.ik(np.array([3.0, 0.0, 0.2]), np.array([0, 1.0, 0]), SEED)
    assert isinstance(far, IkFailure) and far.reason is IkFailureReason.UNREACHABLE
    bad = arm.ik(np.array([np.nan, 0.0, 0.2]), np.array([0, 1.0, 0]), SEED)
    assert isinstance(bad, IkFailure) and bad.reason is IkFailureReason.INVALID_INPUT
    zero_n = arm.ik(np.array([-0.25, 0.0, 0.2]), np.zeros(3), SEED)
    assert isinstance(zero_n, IkFailure) and zero_n.reason is IkFailureReason.INVALID_INPUT
    assert not far  # failures are falsy
    # joint 1 confined to +-0.1 rad: a target off to the side violates it on every branch
    narrow = JointLimits(q_min_rad=(-0.1, *JointLimits().q_min_rad[1:]),
                         q_max_rad=(0.1, *JointLimits().q_max_rad[1:]))
    arm_n = Puma560(Puma560Config(limits=narrow))
    side = arm_n.base_to_stand_point(np.array([0.0, 0.6, 0.0]))
    lim = arm_n.ik(side, arm_n.base_to_stand_vector(np.array([0.0, 1.0, 0.0])), np.zeros(6))
    assert isinstance(lim, IkFailure) and lim.reason is IkFailureReason.JOINT_LIMIT
    # an absurd singularity margin rejects every branch as singular
    arm_s = Puma560(Puma560Config(ik=IkConfig(min_sigma_m=10.0)))
    case = next(iter(strike_cases(0.0, 1, (0.0,))))
    sing = arm_s.ik(case.contact_m, case.normal, SEED)
    assert isinstance(sing, IkFailure) and sing.reason is IkFailureReason.SINGULAR


def test_wrist_singularity_has_zero_task_margin_for_a_face_plate() -> None:
    """Normal along the flange axis: q5 = 0 aligns joints 4 and 6, the task loses rank."""
    arm = Puma560(Puma560Config(racket=replace(RACKET, normal_tilt_rad=0.0)))
    q = np.array([0.3, 0.5, -2.0, 0.4, 0.0, 0.2])
    assert arm.task_sigma_min(q) < 1e-9
    q[4] = 0.6
    assert arm.task_sigma_min(q) > 0.02


def test_limits_are_corkes_qlim_and_consistent() -> None:
    lim = JointLimits()
    np.testing.assert_allclose(np.degrees(lim.q_min), [-160, -45, -225, -110, -100, -266])
    np.testing.assert_allclose(np.degrees(lim.q_max), [160, 225, 45, 170, 100, 266])
    assert np.all(lim.dq_max > 0) and np.all(lim.ddq_max > 0) and np.all(lim.dddq_max > 0)
    arm = Puma560()
    np.testing.assert_allclose(arm.model.lowerPositionLimit, lim.q_min)
    np.testing.assert_allclose(arm.model.upperPositionLimit, lim.q_max)
    with pytest.raises(ValueError):
        JointLimits(dq_max_rad_s=(1.0, 1.0, 1.0, 1.0, 1.0, -1.0))
    with pytest.raises(ValueError):
        JointLimits(q_min_rad=(0.0,) * 6, q_max_rad=(0.0,) * 6)


def test_config_from_toml_tables() -> None:
    text = """
    [base]
    position_m = [-0.6, -0.5, 0.30]
    yaw_rad = 0.9
    [racket]
    tool_offset_m = 0.12
    plate_half_size_m = [0.07, 0.05]
    [limits]
    dq_max_rad_s = [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
    [ik]
    min_sigma_m = 0.01
    """
    cfg = Puma560Config(**tomllib.loads(text))
    assert isinstance(cfg.base, ArmBase) and cfg.base.position_m == (-0.6, -0.5, 0.30)
    assert cfg.racket.tool_offset_m == 0.12 and cfg.racket.plate_half_size_m == (0.07, 0.05)
    assert cfg.limits.dq_max_rad_s[3] == 2.0 and cfg.ik.min_sigma_m == 0.01
    again = Puma560Config(**config_to_dict(cfg))
    assert again == cfg
    with pytest.raises(ValueError):
        Puma560Config(base={"position_m": [0.0, 0.0]})
    with pytest.raises(TypeError):
        Puma560Config(base={"position": [0.0, 0.0, 0.0]})


def test_default_base_places_the_column_as_in_the_paper() -> None:
    base = Puma560Config().base
    assert isinstance(base, ArmBase) and base == packaged_stand().arm_base
    rest = np.array([-0.25, 0.0, 0.20])
    d = math.hypot(base.position_m[0] - rest[0], base.position_m[1] - rest[1])
    assert d == pytest.approx(0.70, abs=0.005)
    assert base.position_m[1] < -0.4  # on the -y side
    # base X points at ball 1's rest position
    bearing = math.atan2(rest[1] - base.position_m[1], rest[0] - base.position_m[0])
    assert bearing == pytest.approx(base.yaw_rad, abs=0.01)


def test_strike_region_impacts_are_reachable(arm: Puma560) -> None:
    """Racket at impact over ball 1's strike region (radius 0.25 m) with the normal within
    30 deg of +y, tangent to the ball's sphere: at least 95% reachable."""
    cases = list(strike_cases(0.25, 7, (-30.0, 0.0, 30.0)))
    ok = sum(not isinstance(arm.ik(c.contact_m, c.normal, SEED), IkFailure) for c in cases)
    assert ok / len(cases) >= 0.95
