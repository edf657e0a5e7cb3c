"""Estimator: each ball's motion model from the tracker's centres (paper sections 3, 4, 7).

Every accepted observation updates the ball's fit in O(1) (linear) or re-fits the spherical
pendulum (nonlinear, on large swings); the new models go out on ss/estimator/motion with
their parameters, epoch, alpha, omega, rest position, covariance, kind and the number of
measurements behind them. Rejected observations (NaN, time going backwards, duplicates,
swapped balls, outliers) are counted by reason and logged; they never change a model.

params: calibration (path; default the user's own, else the packaged one), model_kind
("auto" | "linear" | "nonlinear"), nonlinear_threshold_m (0.05), max_gap_s (1.5), nonlinear_min_interval_s
(0.02: the spherical-pendulum refit at most 50 times a second), stand (path; default the
packaged one: its camera mount gives the pixel pitch); declared with their ranges in ``PARAMS`` (docs/params.md).
"""

from __future__ import annotations

import sys
from dataclasses import replace
from typing import Any

import zenoh

from swingstrike.calibration_file import camera_geometry, load_calibration
from swingstrike.resources import default_calibration
from swingstrike.estimation.estimator import MODEL_KINDS, Estimator, EstimatorConfig
from swingstrike.msgs import BallObservations, ExperimentCommand, MotionEstimate
from swingstrike.runtime import topics
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec, field_default
from swingstrike.runtime.process import process_main
from swingstrike.runtime.trial import TrialGate
from swingstrike.stand import load_stand
from swingstrike.wire import model_to_msg

# Outcomes that are not rejections.
HANDLED = {"accepted", "pending", "strike_restart", "long_gap", "nonlinear_fallback"}
RESTARTS = {"strike_restart", "long_gap"}

#: EstimatorConfig fields a param overrides (their defaults are the config's).
CONFIG_KEYS = ("model_kind", "nonlinear_threshold_m", "max_gap_s", "nonlinear_min_interval_s")

PARAMS = ParamSpec(
    "estimator",
    Param("calibration", str, None, "calibration TOML (unset: the user's own, from "
          "`swingstrike calibrate`, else the packaged one)"),
    Param("model_kind", str, field_default(EstimatorConfig, "model_kind"),
          "\"linear\" (the paper), \"nonlinear\" (spherical pendulum) or \"auto\" "
          "(nonlinear on large swings)", choices=MODEL_KINDS),
    Param("nonlinear_threshold_m", float, field_default(EstimatorConfig, "nonlinear_threshold_m"),
          "with \"auto\": the orbit size from which the nonlinear model is used, m",
          gt=0.0, le=1.0),
    Param("max_gap_s", float, field_default(EstimatorConfig, "max_gap_s"),
          "a measurement this long after the fit's last one restarts the fit, s",
          gt=0.0, le=60.0),
    Param("nonlinear_min_interval_s", float,
          field_default(EstimatorConfig, "nonlinear_min_interval_s"),
          "refit the nonlinear model at most this often (0: every measurement), s",
          ge=0.0, le=10.0),
    Param("stand", str, None, "stand TOML, for its camera mount (unset: the packaged one)"),
)


class EstimatorProcess:
    """Wires swingstrike.estimation.Estimator to the bus."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        self._mount = load_stand(params["stand"]).camera
        cal_path = params["calibration"] or default_calibration()
        cals = load_calibration(cal_path)
        node.log("info", f"calibration: {cal_path}")
        cfg = replace(EstimatorConfig(), **{key: params[key] for key in CONFIG_KEYS})
        self._cal_path = cal_path
        self._base_cfg = cfg
        self._cals = cals
        self.estimator: Estimator | None = None
        self._size: tuple[int, int] | None = None
        self.fit_ids = [0] * len(cals)
        self.pub = node.publisher(topics.MOTION, MotionEstimate,
                                  priority=zenoh.Priority.INTERACTIVE_HIGH, express=True)
        self.gate = TrialGate()
        node.subscribe(topics.COMMAND, ExperimentCommand, self.on_command)
        node.subscribe(topics.OBSERVATIONS, BallObservations, self.on_observations,
                       time_of=lambda m: m.exposure_ns)

    def _ensure(self, width: int, height: int) -> Estimator:
        if self.estimator is None or self._size != (width, height):
            geom = camera_geometry(self._mount, self._cal_path, width, height)
            self.estimator = Estimator(replace(self._base_cfg, camera=geom), self._cals)
            self._size = (width, height)
        return self.estimator

    def on_command(self, cmd: ExperimentCommand) -> None:
        if self.gate.reset(cmd) and self.estimator is not None:
            self.estimator.reset()
            self.fit_ids = [f + 1 for f in self.fit_ids]

    def on_observations(self, obs: BallObservations) -> None:
        if not self.gate.admits(obs.exposure_ns):
            return                      # a field of the previous trial
        if not (obs.width_px and obs.height_px):
            raise ValueError(f"field {obs.frame_seq}: observations without the field size")
        est = self._ensure(obs.width_px, obs.height_px)
        t_s = obs.exposure_ns * 1e-9
        updated = False
        for b in obs.balls:
            if not b.found:
                continue
            model = est.add_observation(int(b.ball), t_s, b.centre_px.col, b.centre_px.row)
            reason = est.last_reason
            if reason in RESTARTS and b.ball < len(self.fit_ids):
                self.fit_ids[b.ball] += 1
                self.node.log("info", f"ball {b.ball + 1}: fit restarted ({reason})")
            if reason not in HANDLED:
                self.node.reject(f"ball {b.ball + 1}", reason)
            updated |= model is not None
        if updated:
            msg = MotionEstimate(t_ns=obs.exposure_ns, frame_seq=obs.frame_seq)
            for i in range(len(self._cals)):
                m = est.model(i)
                if m is not None:
                    model_to_msg(m, msg.models.add(), self.fit_ids[i])
            self.pub.put(msg, obs.exposure_ns)


def setup(node: Node, params: dict[str, Any]) -> EstimatorProcess:
    return EstimatorProcess(node, params)


if __name__ == "__main__":
    sys.exit(process_main(setup))
