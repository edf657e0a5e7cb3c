"""Which of the estimator's motion models the tracker centres a field's windows on.

The tracker predicts each ball's position in a field from the estimator's newest model made
from measurements at least 1.5 field periods older than the field's exposure: the model of
two fields ago. Not simply the newest model to have arrived: which model has arrived when
a field is processed is a race between processes, and a replay (``replay --replace``) must
place the same windows as the run did.
"""

from __future__ import annotations

from collections import deque
from typing import Generic, TypeVar

M = TypeVar("M")

DEFAULT_FIELD_PERIOD_NS = 40_000_000     # 25 fields/s, until two exposures say otherwise
KEPT_PER_BALL = 8                        # recent models kept per ball
AGE_FIELDS = 1.5                         # a model is usable this many periods after its time


class EstimatorModels(Generic[M]):
    """The recent models per ball, and the choice for each field."""

    def __init__(self) -> None:
        self._history: dict[int, deque[tuple[int, M]]] = {}
        self._last_exposure_ns: int | None = None
        self.period_ns = DEFAULT_FIELD_PERIOD_NS

    def add(self, t_ns: int, ball: int, model: M) -> None:
        """A model of ``ball`` made from measurements up to ``t_ns`` (the estimate's time)."""
        self._history.setdefault(ball, deque(maxlen=KEPT_PER_BALL)).append((t_ns, model))

    def clear(self) -> None:
        """Forget every model (a new trial: the balls are somewhere else)."""
        self._history.clear()

    def __bool__(self) -> bool:
        return bool(self._history)

    def for_field(self, exposure_ns: int) -> dict[int, M]:
        """Each ball's newest model at least ``AGE_FIELDS`` periods older than the field
        exposed at ``exposure_ns``; the field period is that between the last two fields
        (fields must come in exposure order for it, as they do)."""
        if self._last_exposure_ns is not None and exposure_ns > self._last_exposure_ns:
            self.period_ns = exposure_ns - self._last_exposure_ns
        self._last_exposure_ns = exposure_ns
        limit = exposure_ns - int(AGE_FIELDS * self.period_ns)
        chosen: dict[int, M] = {}
        for ball, history in self._history.items():
            for t_ns, model in reversed(history):
                if t_ns <= limit:
                    chosen[ball] = model
                    break
        return chosen
