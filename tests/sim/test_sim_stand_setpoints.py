"""The simulated arm takes a setpoint at its sender's stamp plus the command latency, so the
world's physics does not depend on when the simulator process got the CPU; a setpoint that
comes after its moment is counted (evaluation voids that trial), one from the future is not
believed."""

from __future__ import annotations

import time

import numpy as np
import pytest

from swingstrike.msgs import ArmSetpoint
from swingstrike.procs.sim_stand import SimStand
from swingstrike.sim.stand import SimulatedStand
from swingstrike.runtime.config import BusConfig, ProcessConfig
from swingstrike.runtime.node import Node

from conftest import free_port


@pytest.fixture
def stand():
    node = Node(ProcessConfig(name="sim_stand", module="x"),
                BusConfig(hub=f"tcp/127.0.0.1:{free_port()}"), install_signal_handlers=False)
    try:
        yield SimStand(node, {"seed": 3}).stand
    finally:
        node.close()


def _setpoint(stand: SimulatedStand, sent_s: float, seq: int) -> ArmSetpoint:
    sp = ArmSetpoint(t_ns=int(sent_s * 1e9), seq=seq)
    sp.q.extend(np.asarray(stand.driver.controller.state.q) + 0.01)
    return sp


def _compute_ahead(stand: SimulatedStand, until_s: float) -> None:
    """Advance the world (1 ms steps) to ``until_s``, as the stand computes ahead."""
    while stand.world.t_s < until_s:
        stand.world.step(stand.dt, stand.racket_state(), max_substep_s=stand.dt)


def _effective_times(stand: SimulatedStand) -> list[float]:
    return [t for t, _ in stand.driver.controller._pending]


def test_setpoints_take_effect_at_the_senders_stamp_plus_latency(stand) -> None:
    latency = stand.driver.command_latency_s
    now = time.monotonic()
    assert stand.world.t_s <= now          # the world started when the stand was built
    sent = now - 0.05                      # waited 50 ms in the inbox (process descheduled)
    stand.on_setpoint(_setpoint(stand, sent, 1))
    assert _effective_times(stand)[-1] == pytest.approx(sent + latency, abs=1e-9)
    assert stand.setpoints_late == 0


def test_a_setpoint_after_its_moment_is_counted_and_cannot_rewrite_the_past(stand) -> None:
    latency = stand.driver.command_latency_s
    now = time.monotonic()
    _compute_ahead(stand, now + 0.015)
    stand.on_setpoint(_setpoint(stand, now - latency - 0.1, 1))    # its moment is past
    assert stand.setpoints_late == 1
    # it takes effect at the world's present, not in the past it already computed
    assert _effective_times(stand)[-1] == pytest.approx(stand.world.t_s, abs=1e-9)


def test_a_stamp_from_the_future_is_taken_as_now(stand) -> None:
    latency = stand.driver.command_latency_s
    before = time.monotonic()
    stand.on_setpoint(_setpoint(stand, before + 10.0, 1))
    after = time.monotonic()
    eff = _effective_times(stand)[-1]
    assert before + latency <= eff <= after + latency
    assert stand.setpoints_late == 0
    # and the next genuine setpoint is not refused for being "earlier" than it
    stand.on_setpoint(_setpoint(stand, time.monotonic(), 2))
    assert len(_effective_times(stand)) == 2


def test_a_setpoint_the_controller_refuses_is_a_value_error_and_changes_nothing(stand) -> None:
    sp = ArmSetpoint(t_ns=int(time.monotonic() * 1e9), seq=7)
    sp.q.extend([0.0] * 5)
    with pytest.raises(ValueError, match="setpoint 7 rejected by the controller: expected 6 "
                                         "joint angles, got 5"):
        stand.on_setpoint(sp)
    nan = _setpoint(stand, time.monotonic(), 8)
    nan.q[2] = float("nan")
    with pytest.raises(ValueError, match="non-finite joint angle"):
        stand.on_setpoint(nan)
    assert _effective_times(stand) == [] and stand.driver.state().setpoints_rejected == 2


def test_a_setpoint_waiting_for_the_next_wake_is_never_late(stand) -> None:
    """Setpoints do not wake the stand's loop: one sent just after a wake waits up to the
    node's idle wake before it is applied. The world computes ahead at most the command
    latency less that wait, so even then its moment has not been computed."""
    from swingstrike.runtime.node import IDLE_WAKE_S
    from swingstrike.sim.clock import SETPOINT_WAIT_S

    assert SETPOINT_WAIT_S >= IDLE_WAKE_S
    latency = stand.driver.command_latency_s
    assert stand.lookahead_s <= latency - SETPOINT_WAIT_S
    now = time.monotonic()
    _compute_ahead(stand, now + stand.lookahead_s)        # as far ahead as a tick goes
    # sent at `now`, applied only a whole idle wake later, when the world is that far on
    _compute_ahead(stand, now + SETPOINT_WAIT_S + stand.lookahead_s)
    stand.on_setpoint(_setpoint(stand, now, 1))
    assert stand.setpoints_late == 0
    assert _effective_times(stand) == [pytest.approx(now + latency, abs=1e-9)]
