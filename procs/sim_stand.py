"""The simulated stand: the world's physics in real time, its camera, and the arm's driver.

Nothing of the pipeline runs here. The world (two spherical pendulums, the target, the
racket) steps at the physics rate on the machine's monotonic clock; at every field time the
camera renders a field from the balls' positions over the exposure and sends it on
ss/sim/camera/NAME (the camera "cable" the grabber's sim source reads); the simulated arm
driver (swingstrike.arm.driver.SimArmDriver) follows ss/arm/setpoint and reports
ss/arm/state like a real arm driver; the ground truth goes out on ss/sim/truth for
evaluation only. The loop is swingstrike.sim.stand.SimulatedStand.

Trials: an ss/experiment/command with action "reset" draws a new trial of its operation
from its seed. At start the stand hangs the balls (a trial of ``operation``, default
"free", from ``seed``) after ``balls_hung_after_s``, so the grabber's first fields show the
background alone.

params: stand (path to a stand TOML, default the packaged one), camera ("cam0"), seed (1),
operation ("free"), balls_hung_after_s (1.0), truth_rate_hz (25), field_rate_hz (override
the camera's), strings (true: draw the strings), lookahead_s (0.015: how far ahead of the
clock the world is computed, so that rendering a field never makes it late; capped at the
arm's command latency); declared with their ranges in ``PARAMS`` (docs/params.md).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import zenoh

from swingstrike.arm.driver import SimArmDriver
from swingstrike.arm.kernels import warm_up as warm_up_servo
from swingstrike.arm.stand_arm import arm_of
from swingstrike.msgs import ArmSetpoint, ArmState, ExperimentCommand, Frame, SimTruth
from swingstrike.runtime import topics
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec
from swingstrike.runtime.process import process_main
from swingstrike.sim.camera import Camera
from swingstrike.sim.clock import LOOKAHEAD_S
from swingstrike.sim.config import StandConfig, load_stand_config
from swingstrike.sim.stand import Cable, Publisher, SimulatedStand, StandSettings
from swingstrike.sim.stand_file import camera_config

PARAMS = ParamSpec(
    "sim_stand",
    Param("stand", str, None, "stand TOML (unset: the packaged one)"),
    Param("camera", str, "cam0", "camera name (topic ss/sim/camera/NAME)"),
    Param("seed", int, 1, "seed of the first trial and of the camera noise", ge=0, le=2**32 - 1),
    Param("operation", str, "free", "the first trial's operation (an [operations.*] of the "
          "stand file)"),
    Param("balls_hung_after_s", float, 1.0, "the balls are hung this long after the start "
          "(the background is captured before), s", ge=0.0, le=3600.0),
    Param("truth_rate_hz", float, 25.0, "ss/sim/truth messages per second, Hz", gt=0.0, le=1000.0),
    Param("arm_state_rate_hz", float, 100.0, "ss/arm/state messages per second, Hz",
          gt=0.0, le=1000.0),
    Param("field_rate_hz", float, None, "camera fields per second (unset: the stand file's), Hz",
          gt=0.0, le=2000.0),
    Param("width_px", int, None, "field width (unset: the stand file's), px", ge=8, le=4096),
    Param("height_px", int, None, "field height (unset: the stand file's), px", ge=8, le=4096),
    Param("noise_sigma_grey", float, None, "sensor noise (unset: the stand file's), grey levels",
          ge=0.0, le=255.0),
    Param("exposure_s", float, None, "exposure time (unset: the stand file's), s", ge=0.0, le=1.0),
    Param("strings", bool, True, "draw the strings"),
    Param("lookahead_s", float, LOOKAHEAD_S, "the world is computed this far ahead of the "
          "clock (capped at the arm's command latency less 50 ms), s", ge=0.0, le=1.0),
)


class SimStand:
    """The process around :class:`SimulatedStand`: its camera, arm driver and bus."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        stand_path = Path(params["stand"]) if params["stand"] else None
        config: StandConfig = load_stand_config(stand_path)
        overrides = {key: params[key] for key in ("field_rate_hz", "width_px", "height_px",
                                                  "noise_sigma_grey", "exposure_s")
                     if params[key] is not None}
        camera = Camera(camera_config(stand_path, overrides), seed=params["seed"])
        now = time.monotonic()
        settings = StandSettings(camera_name=params["camera"], seed=params["seed"],
                                 operation=params["operation"],
                                 balls_hung_after_s=params["balls_hung_after_s"],
                                 truth_period_s=1.0 / params["truth_rate_hz"],
                                 arm_period_s=1.0 / params["arm_state_rate_hz"],
                                 lookahead_s=params["lookahead_s"], draw_strings=params["strings"])
        # A physical world is never held up by whoever watches it: a camera whose reader
        # falls behind loses fields, it does not stop the balls. So the camera cable and the
        # arm state drop a sample when their link is congested (zenoh would otherwise block
        # the world's put until a slow subscriber, the recorder say, catches up).
        publishers: dict[Cable, Publisher] = {
            Cable.FIELD: node.publisher(topics.SIM_CAMERA.format(camera=settings.camera_name),
                                        Frame, shm=True, drop_when_congested=True),
            Cable.TRUTH: node.publisher(topics.TRUTH, SimTruth)}
        node.subscribe(topics.COMMAND, ExperimentCommand, self.on_command)
        # The simulated arm and its controller: the arm driver of this stand.
        driver = SimArmDriver.at_ready(arm_of(config.description), t0_s=now)
        warm_up_servo()   # the compiled servo step, loaded now rather than at the first strike
        publishers[Cable.ARM_STATE] = node.publisher(topics.ARM_STATE, ArmState,
                                                     priority=zenoh.Priority.REAL_TIME,
                                                     drop_when_congested=True)
        self.stand = SimulatedStand(config, camera, driver, settings, node, publishers,
                                    clock_s=time.monotonic, clock_ns=time.monotonic_ns,
                                    now_s=now)
        # Setpoints do not wake the loop: each takes effect at its sent time + the command
        # latency (0.23 s), far beyond what the world computes ahead (lookahead_s), so the
        # next wake (an output instant, at least every arm-state period) applies it in time
        # and 100 wakes a second are saved.
        node.subscribe(topics.SETPOINT, ArmSetpoint, self.stand.on_setpoint, wake=False)
        node.at_deadlines(self.stand.tick)
        node.log("info", f"simulated stand: {camera.width_px}x{camera.height_px} at "
                         f"{1 / camera.field_period_s:g} Hz, physics at {1 / self.stand.dt:g} Hz, "
                         f"seed {settings.seed}")

    def on_command(self, cmd: ExperimentCommand) -> None:
        # (subscribed before the arm is loaded, as ever; handled only once setup is done)
        self.stand.on_command(cmd)


def setup(node: Node, params: dict[str, Any]) -> SimStand:
    return SimStand(node, params)


if __name__ == "__main__":
    sys.exit(process_main(setup))
