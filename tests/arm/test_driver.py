"""The simulated arm driver: the simulated controller behind the ArmDriver interface."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swingstrike.arm.controller import ControllerConfig
from swingstrike.arm.driver import ArmDriver, DriverState, SimArmDriver
from swingstrike.arm.stand_arm import load_arm, ready_configuration

ARM = load_arm()
Q0 = ready_configuration(ARM)


@pytest.fixture
def driver() -> SimArmDriver:
    return SimArmDriver.at_ready(ARM, t0_s=100.0)


def test_it_starts_at_rest_in_the_ready_configuration(driver: SimArmDriver) -> None:
    as_driver: ArmDriver = driver            # it has the interface's shape (mypy checks it)
    s = as_driver.state()
    assert isinstance(s, DriverState) and s.t_s == 100.0
    assert s.q == Q0.tolist() and s.dq == [0.0] * 6 and not s.watchdog
    assert driver.name == "sim"
    assert driver.command_latency_s == driver.controller.config.command_latency_s
    np.testing.assert_allclose(driver.racket_state().position_m,
                               ARM.racket_state(Q0, np.zeros(6), "stand").position_m)


def test_setpoints_are_checked_as_the_controller_checks_them() -> None:
    driver = SimArmDriver.at_ready(ARM, t0_s=100.0, config=ControllerConfig(
        watchdog_timeout_s=100.0))
    assert not driver.command(100.0, list(Q0[:5]))
    assert driver.last_rejection == "expected 6 joint angles, got 5"
    assert not driver.command(100.0, [math.nan] * 6)
    assert driver.last_rejection == "non-finite joint angle"
    assert driver.command(100.0, [1e6] * 6)             # clamped into the position limits
    assert not driver.command(99.0, list(Q0))           # earlier than the previous one
    assert driver.state().setpoints_rejected == 3
    driver.advance(105.0)
    np.testing.assert_allclose(driver.state().q, ARM.limits.q_max, atol=1e-6)


def test_it_follows_a_setpoint_after_the_latency_and_counts_its_motion(
        driver: SimArmDriver) -> None:
    latency = driver.command_latency_s
    assert driver.command(100.0, list(Q0 + 0.05))
    driver.advance(100.0 + latency)
    assert driver.motion_count == 0 and driver.state().q == Q0.tolist()
    driver.advance(100.0 + latency + 0.1)
    assert driver.motion_count > 0 and np.all(np.array(driver.state().q) > Q0)
    assert driver.state().t_s == pytest.approx(100.0 + latency + 0.1)


def test_hold_stops_the_arm(driver: SimArmDriver) -> None:
    driver.command(100.0, list(Q0 + 0.5))
    driver.advance(100.0 + driver.command_latency_s + 0.1)
    driver.hold()
    driver.advance(102.0)
    s = driver.state()
    assert s.watchdog and s.dq == [0.0] * 6
