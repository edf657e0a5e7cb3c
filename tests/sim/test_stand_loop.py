"""The simulated stand's loop on a fake clock: every output goes out at its due instant on
the physics step grid, a late tick is caught up and told, a trial is hung at its start."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest

from swingstrike.arm.driver import ArmDriver, DriverState
from swingstrike.arm.racket import RacketState
from swingstrike.msgs import ArmSetpoint, ExperimentCommand
from swingstrike.sim.camera import Camera
from swingstrike.sim.config import load_stand_config
from swingstrike.sim.stand import Cable, SimulatedStand, StandSettings
from swingstrike.sim.stand_file import camera_config

CFG = load_stand_config()
T0_S = 1000.0


class FakeClock:
    def __init__(self) -> None:
        self.t = T0_S

    def s(self) -> float:
        return self.t

    def ns(self) -> int:
        return int(round(self.t * 1e9))


class HeldArm:
    """An arm driver whose arm never moves: its racket waits well clear of the balls."""

    name = "held"
    command_latency_s = 0.23
    last_rejection = ""
    motion_count = 0

    def __init__(self) -> None:
        self.t_s = T0_S
        self.commands: list[tuple[float, list[float]]] = []
        self.held = False

    def command(self, t_sent_s: float, q: Sequence[float]) -> bool:
        self.commands.append((t_sent_s, list(q)))
        return True

    def advance(self, t_s: float) -> None:
        self.t_s = t_s

    def state(self) -> DriverState:
        return DriverState(t_s=self.t_s, q=[0.0] * 6, dq=[0.0] * 6, ddq=[0.0] * 6,
                           watchdog=False, setpoints_rejected=0)

    def racket_state(self) -> RacketState:
        rot = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])   # normal +y
        return RacketState(position_m=np.array([-0.40, -0.45, 0.40]), rotation=rot,
                           velocity_m_s=np.zeros(3), angular_velocity_rad_s=np.zeros(3),
                           plate_half_size_m=(0.075, 0.05), plate_half_thickness_m=0.002)

    def hold(self) -> None:
        self.held = True


class Host:
    def __init__(self) -> None:
        self.status = "ok"
        self.extra_dropped = 0
        self.logs: list[tuple[str, str]] = []

    def log(self, level: str, text: str) -> None:
        self.logs.append((level, text))

    def note_latency(self, latency_us: float) -> None:
        pass

    def note_processing(self, processing_ns: int) -> None:
        pass


class Cables:
    """The stand's publishers: what went out on each cable, and when (fake clock)."""

    def __init__(self, clock: FakeClock) -> None:
        self.sent: list[tuple[float, Cable, Any, int]] = []
        self.clock = clock

    def publisher(self, cable: Cable) -> Any:
        outer = self

        class _Pub:
            def put(self, msg: Any, t_ns: int) -> None:
                outer.sent.append((outer.clock.t, cable, msg, t_ns))

        return _Pub()

    def on(self, cable: Cable) -> list[tuple[float, Any, int]]:
        return [(at, msg, t_ns) for at, c, msg, t_ns in self.sent if c is cable]


def _stand(clock: FakeClock) -> tuple[SimulatedStand, Host, Cables]:
    host, cables = Host(), Cables(clock)
    settings = StandSettings(camera_name="cam0", seed=3, operation="free",
                             balls_hung_after_s=0.1, truth_period_s=0.04, arm_period_s=0.01,
                             lookahead_s=0.015, draw_strings=True)
    driver: ArmDriver = HeldArm()
    stand = SimulatedStand(CFG, Camera(camera_config(None), seed=3), driver, settings, host,
                           {c: cables.publisher(c) for c in Cable},
                           clock_s=clock.s, clock_ns=clock.ns, now_s=clock.t)
    return stand, host, cables


def _run(stand: SimulatedStand, clock: FakeClock, until_s: float) -> None:
    """The node's loop: wake at each deadline the stand gives (never before)."""
    while clock.t < until_s:
        clock.t = max(clock.t, stand.tick())


def test_every_output_goes_out_at_its_due_instant_on_the_step_grid() -> None:
    clock = FakeClock()
    stand, host, cables = _stand(clock)
    _run(stand, clock, T0_S + 1.0)
    fields = cables.on(Cable.FIELD)
    period, half_exposure = stand.camera.field_period_s, 0.5 * stand.camera.exposure_s
    assert len(fields) == 25
    assert [msg.header.seq for _, msg, _ in fields] == list(range(25))
    for at, msg, t_ns in fields:
        assert msg.header.exposure_ns == t_ns
        # exposed around a multiple of the field period, out when its exposure has ended
        assert (t_ns * 1e-9 / period) == pytest.approx(round(t_ns * 1e-9 / period), abs=1e-6)
        assert at == pytest.approx(t_ns * 1e-9 + half_exposure, abs=1e-3 + 1e-9)
        assert at >= t_ns * 1e-9 + half_exposure - 1e-9
        assert msg.header.published_ns == int(round(at * 1e9))
    arm = cables.on(Cable.ARM_STATE)
    assert len(arm) == 100 and all(msg.driver == "held" for _, msg, _ in arm)
    assert np.diff([t_ns for _, _, t_ns in arm]) == pytest.approx(1e7, abs=1e3)
    for at, msg, _ in arm:
        assert at == pytest.approx(msg.t_ns * 1e-9, abs=1e-9)     # sent at its world time
    truth = cables.on(Cable.TRUTH)
    assert len(truth) == 25 and all(msg.world_lag_max_s == 0.0 for _, msg, _ in truth)
    assert host.status == "ok" and host.logs == [] and stand.lag.late_outputs == 0
    # the world is computed ahead of the clock, never more than lookahead_s
    assert clock.t < stand.world.t_s <= clock.t + stand.lookahead_s + 1e-9


def test_a_late_tick_is_caught_up_counted_and_told() -> None:
    clock = FakeClock()
    stand, host, cables = _stand(clock)
    _run(stand, clock, T0_S + 0.5)
    clock.t += 0.030                                   # the machine stalled 30 ms
    _run(stand, clock, T0_S + 1.0)
    assert stand.lag.late_outputs > 0 and host.status.startswith("world behind real time")
    assert [level for level, _ in host.logs] == ["error"]
    late = [msg.world_lag_max_s for _, msg, _ in cables.on(Cable.TRUTH) if msg.world_lag_max_s]
    assert late and max(late) == pytest.approx(0.030, abs=0.011)
    # no output lost: the fields still come one a period
    assert len(cables.on(Cable.FIELD)) == 25
    assert clock.t < stand.world.t_s <= clock.t + stand.lookahead_s + 1e-9


def test_a_trial_is_hung_when_the_world_reaches_its_start() -> None:
    clock = FakeClock()
    stand, host, cables = _stand(clock)
    _run(stand, clock, T0_S + 0.3)
    start_s = T0_S + 0.5
    stand.on_command(ExperimentCommand(action="reset", operation=3, seed=7, trial=4,
                                       t_ns=int(clock.t * 1e9), start_ns=int(start_s * 1e9)))
    _run(stand, clock, T0_S + 1.0)
    assert host.logs == [("info", "trial 4: combo, seed 7")]
    assert stand.world.trial is not None and stand.world.trial.operation == "combo"
    for _, msg, _ in cables.on(Cable.TRUTH):
        assert msg.trial == (4 if msg.t_ns * 1e-9 >= start_s - 1e-9 else 0)


def test_setpoints_go_to_the_driver_at_their_senders_stamp() -> None:
    clock = FakeClock()
    stand, _, _ = _stand(clock)
    sp = ArmSetpoint(t_ns=int((clock.t - 0.05) * 1e9), seq=1)
    sp.q.extend([0.1] * 6)
    stand.on_setpoint(sp)
    driver = stand.driver
    assert isinstance(driver, HeldArm)
    assert driver.commands == [(pytest.approx(clock.t - 0.05), [0.1] * 6)]
