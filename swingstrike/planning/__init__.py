"""Strike planning (paper sections 5 and 6): strike times, aiming, racket pose, time budget.

The names below are imported on first use (swingstrike.lazy). A refusal (of a plan or of a
strike motion) is swingstrike.refusal's Refusal.
"""

from swingstrike.lazy import lazy_exports

__getattr__, __dir__ = lazy_exports(__name__, {
    "geometry": ["BallGeometry", "ImpactConfig", "StandGeometry"],
    "config": ["PlannerConfig"],
    "plan": ["ExpectedErrors", "ModelRef", "Plan"],
    "planner": ["StrikePlanner"],
    "strike_time": ["Root", "StrikeTimeConfig", "TauTable"],
})

__all__ = sorted(__dir__())
