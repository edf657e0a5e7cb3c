"""Numbers for the scene's tests: two balls' models and a truth message."""

from __future__ import annotations

import numpy as np

from swingstrike.estimation.model import MotionModel
from swingstrike.msgs import MotionEstimate, SimTruth
from swingstrike.wire import model_to_msg


def model(ball: int, epoch_s: float, amplitude_m: float) -> MotionModel:
    return MotionModel(kind="linear", ball=ball, epoch_s=epoch_s, alpha_per_s=0.01,
                       omega_rad_s=2.1, params=np.array([amplitude_m, 0.0, 0.0, amplitude_m / 2]),
                       rest_x_m=0.2 * ball, rest_y_m=0.0, covariance=np.eye(4) * 1e-8,
                       residual_rms_m=1e-4, n_measurements=30, first_time_s=epoch_s - 1.0,
                       last_time_s=epoch_s)


def estimate(epoch_s: float, amplitude_m: float) -> MotionEstimate:
    est = MotionEstimate()
    for ball in (0, 1):
        model_to_msg(model(ball, epoch_s, amplitude_m), est.models.add())
    return est


def truth(t_s: float, q: list[float]) -> SimTruth:
    t = SimTruth(t_ns=round(t_s * 1e9), target_standing=True)
    t.arm_q.extend(q)
    for i in range(2):
        b = t.balls.add()
        b.position.x, b.position.y, b.position.z = 0.2 * i, 0.05, -2.2
    return t
