"""The simulated stand's messages: a camera field, an arm state, the ground truth."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swingstrike.arm.driver import DriverState
from swingstrike.msgs import ArmState, Frame, FrameHeader, SimTruth
from swingstrike.sim.events import ImpactEvent
from swingstrike.arm.racket import RacketState
from swingstrike.sim.world import WorldTruth


def field_message(seq: int, exposure_ns: int, camera: str, image: np.ndarray) -> Frame:
    """The field ``image`` (H, W uint8) exposed around ``exposure_ns`` as sent on the camera
    cable; its header's published_ns is stamped when it goes out."""
    h, w = image.shape
    return Frame(header=FrameHeader(seq=seq, exposure_ns=exposure_ns, camera=camera,
                                    source="sim", width=w, height=h),
                 encoding="mono8", data=image.tobytes())


def arm_state_message(state: DriverState, driver: str) -> ArmState:
    """The ss/arm/state of the arm driver ``driver`` in ``state``."""
    return ArmState(t_ns=int(round(state.t_s * 1e9)), watchdog=state.watchdog, driver=driver,
                    setpoints_rejected=state.setpoints_rejected, q=state.q, dq=state.dq,
                    ddq=state.ddq)


def truth_message(truth: WorldTruth, trial: int, arm_q: Sequence[float],
                  racket: RacketState | None, events: Sequence[ImpactEvent]) -> SimTruth:
    """The ss/sim/truth of ``truth`` in trial number ``trial``, with the arm's joints
    ``arm_q`` (rad), its racket and the impact ``events`` since the last one; its
    world_lag_max_s and setpoints_late are filled in when it goes out."""
    msg = SimTruth(t_ns=int(round(truth.t_s * 1e9)), trial=trial,
                   target_standing=truth.target.standing if truth.target else True)
    msg.arm_q.extend(arm_q)
    r = racket
    if r is not None:
        msg.racket_position.x, msg.racket_position.y, msg.racket_position.z = map(float, r.position_m)
        msg.racket_normal.x, msg.racket_normal.y, msg.racket_normal.z = map(float, r.normal)
    for i in range(2):
        b = msg.balls.add()
        b.position.x, b.position.y, b.position.z = map(float, truth.positions_m[i])
        b.velocity.x, b.velocity.y, b.velocity.z = map(float, truth.velocities_m_s[i])
        b.spin_rad_s = float(truth.spin_rad_s[i])
        b.string_taut = bool(truth.string_taut[i])
    for ev in events:
        e = msg.events.add()
        e.t_s = ev.t_s
        e.kind = str(getattr(ev.kind, "value", ev.kind))
        e.bodies = "-".join(map(str, ev.bodies))
        e.point.x, e.point.y, e.point.z = map(float, ev.point_m)
        e.normal.x, e.normal.y, e.normal.z = map(float, ev.normal)
        e.impulse_n_s = float(np.linalg.norm(ev.impulse_N_s))
    return msg
