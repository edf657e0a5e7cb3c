"""Motion estimation (paper sections 3, 4, 7): pseudo-measurements, motion models, calibration."""

from swingstrike.estimation.calibrate import (
    BallOscillationFit,
    CalibrationConfig,
    CalibrationResult,
    calibrate_stand,
    fit_ball_oscillation,
)
from swingstrike.estimation.dynamics import PendulumParams
from swingstrike.estimation.estimator import REASONS, Estimator, EstimatorConfig
from swingstrike.estimation.linear import BallFit, LinearFit, LinearFitConfig
from swingstrike.estimation.model import (
    MotionModel,
    deflection_at,
    evaluate,
    position_at,
    position_sigma_at,
    positions,
    state_at,
)
from swingstrike.estimation.nonlinear import (
    NonlinearConfig,
    NonlinearFitResult,
    NonlinearTrack,
    NotPhysical,
    fit_nonlinear,
    nonlinear_model,
)
from swingstrike.estimation.pseudo import (
    BallCalibration,
    CameraGeometry,
    PseudoConfig,
    PseudoMap,
    k_phi_from_rest_images,
)

__all__ = [
    "REASONS",
    "BallCalibration",
    "BallFit",
    "BallOscillationFit",
    "CalibrationConfig",
    "CalibrationResult",
    "CameraGeometry",
    "Estimator",
    "EstimatorConfig",
    "LinearFit",
    "LinearFitConfig",
    "MotionModel",
    "NonlinearConfig",
    "NonlinearFitResult",
    "NonlinearTrack",
    "NotPhysical",
    "PendulumParams",
    "PseudoConfig",
    "PseudoMap",
    "calibrate_stand",
    "deflection_at",
    "evaluate",
    "fit_ball_oscillation",
    "fit_nonlinear",
    "k_phi_from_rest_images",
    "nonlinear_model",
    "position_at",
    "position_sigma_at",
    "positions",
    "state_at",
]
