"""What the stand needs from an arm driver (``ArmDriver``), and the simulated one."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from swingstrike.arm.controller import ArmController, ControllerConfig
from swingstrike.arm.puma560 import Puma560
from swingstrike.arm.racket import RacketState
from swingstrike.arm.stand_arm import ready_configuration


@dataclass(frozen=True)
class DriverState:
    """The arm's joint state at ``t_s`` (s, monotonic): q (rad), dq (rad/s), ddq (rad/s^2)
    as plain floats; ``watchdog`` True while it holds because setpoints stopped;
    ``setpoints_rejected`` counts refused setpoints (the fields of an ss/arm/state)."""

    t_s: float
    q: list[float]
    dq: list[float]
    ddq: list[float]
    watchdog: bool
    setpoints_rejected: int


class ArmDriver(Protocol):
    """An arm driver: takes joint position setpoints, follows them in time, reports.

    The shape of upkie's backends (one small interface, a simulated and a real
    implementation). The simulated stand runs :class:`SimArmDriver` inside its world,
    because the racket is a body of the physics; a real driver would be its own process
    reading ss/arm/setpoint and publishing ss/arm/state (docs/arm.md, "The arm driver").
    """

    #: the driver's name in ss/arm/state ("sim" for the simulated one)
    name: str

    @property
    def command_latency_s(self) -> float:
        """A setpoint sent at t takes effect at t + this (s)."""
        ...

    @property
    def last_rejection(self) -> str:
        """Why the latest refused setpoint was refused ('' before any)."""
        ...

    @property
    def motion_count(self) -> int:
        """Changes whenever the joints moved: unchanged, what was computed from the joint
        state (the racket's pose) still holds."""
        ...

    def command(self, t_sent_s: float, q: Sequence[float]) -> bool:
        """Accept the joint position setpoint ``q`` (rad) sent at ``t_sent_s`` (s); False
        (nothing else changes) for anything but 6 finite numbers, an earlier time than the
        previous setpoint's or a full queue. Out-of-range positions are clamped."""
        ...

    def advance(self, t_s: float) -> None:
        """Follow the setpoints up to time ``t_s`` (s)."""
        ...

    def state(self) -> DriverState:
        """The joint state now."""
        ...

    def racket_state(self) -> RacketState:
        """The racket's pose and twist (stand frame) from the joint state now."""
        ...

    def hold(self) -> None:
        """Stop: drop the setpoints in flight, brake within the limits and hold there."""
        ...


class SimArmDriver:
    """The simulated arm driver: the simulated controller (:class:`ArmController`) as an
    :class:`ArmDriver`; its clock is the world's (``advance`` with the physics)."""

    name = "sim"

    def __init__(self, controller: ArmController) -> None:
        self.controller = controller

    @classmethod
    def at_ready(cls, arm: Puma560, t0_s: float,
                 config: ControllerConfig | None = None) -> SimArmDriver:
        """The simulated controller at rest in the stand's ready configuration at ``t0_s``."""
        return cls(ArmController(config if config is not None else ControllerConfig(),
                                 ready_configuration(arm), arm, t0_s=t0_s))

    @property
    def command_latency_s(self) -> float:
        return self.controller.config.command_latency_s

    @property
    def last_rejection(self) -> str:
        return self.controller.last_rejection

    @property
    def motion_count(self) -> int:
        return self.controller.motion_count

    def command(self, t_sent_s: float, q: Sequence[float]) -> bool:
        return self.controller.command(t_sent_s, list(q))

    def advance(self, t_s: float) -> None:
        self.controller.advance(t_s)

    def state(self) -> DriverState:
        c = self.controller
        q, dq, ddq = c.joint_lists()
        return DriverState(t_s=c.t_s, q=q, dq=dq, ddq=ddq, watchdog=c.mode == "watchdog",
                           setpoints_rejected=c.setpoints_rejected)

    def racket_state(self) -> RacketState:
        return self.controller.racket_state()

    def hold(self) -> None:
        self.controller.hold()
