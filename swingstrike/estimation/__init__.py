"""Motion estimation (paper sections 3, 4, 7): pseudo-measurements, motion models, calibration.

The names below are imported on first use (swingstrike.lazy): a process that needs only
the motion model does not pay for calibration's scipy at startup.
"""

from swingstrike.lazy import lazy_exports

__getattr__, __dir__ = lazy_exports(__name__, {
    "calibrate": ["BallOscillationFit", "CalibrationConfig", "CalibrationResult",
                  "calibrate_stand", "fit_ball_oscillation"],
    "dynamics": ["PendulumParams"],
    "estimator": ["REASONS", "Estimator", "EstimatorConfig"],
    "linear": ["BallFit", "LinearFit", "LinearFitConfig"],
    "model": ["MotionModel", "deflection_at", "evaluate", "position_at", "position_sigma_at",
              "positions", "state_at"],
    "nonlinear": ["NonlinearConfig", "NonlinearFitResult", "NonlinearTrack", "NotPhysical",
                  "fit_nonlinear", "nonlinear_model"],
    "pseudo": ["BallCalibration", "PseudoConfig", "PseudoMap",
               "k_phi_from_rest_images"],
})

__all__ = sorted(__dir__())
