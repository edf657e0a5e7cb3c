"""The vision loop of the paper's section 2: find and follow the balls' image centres.

The names below are imported on first use (swingstrike.lazy): a process that needs only
the results' types (the estimator, the planner) does not import OpenCV and numba.
"""

from swingstrike.lazy import lazy_exports

__getattr__, __dir__ = lazy_exports(__name__, {
    "config": ["TrackerConfig", "WindowGeometry"],
    "results": ["BallResult", "FieldFlag", "FieldResult", "Flag", "FrameError",
                "NoBackgroundError", "Window"],
    "tracker": ["Tracker"],
})

__all__ = sorted(__dir__())
