"""The tracker process's work without a bus: background, models, prediction, status."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import zenoh

from swingstrike.estimation.model import MotionModel, position_at
from swingstrike.msgs import MotionEstimate
from swingstrike.resources import default_calibration
from swingstrike.stand import load_stand
from swingstrike.vision import TrackerConfig
from swingstrike.vision.session import NOT_FOUND_STATUS_AFTER_S, TrackerSession
from swingstrike.wire import model_to_msg

from vision.vision_helpers import camera


class Clock:
    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def _session(calibration: Any = None, use_estimator: bool = True,
             clock: Clock | None = None) -> tuple[TrackerSession, list[tuple[str, str]]]:
    logged: list[tuple[str, str]] = []
    session = TrackerSession(TrackerConfig(), load_stand(None).camera,
                             calibration or default_calibration(), use_estimator,
                             lambda level, text: logged.append((level, text)),
                             clock=clock or Clock())
    return session, logged


def _estimate(t_ns: int) -> MotionEstimate:
    """Both balls swinging 5 cm, the models made at ``t_ns``."""
    est = MotionEstimate(t_ns=t_ns)
    for ball in (0, 1):
        m = MotionModel(kind="linear", ball=ball, epoch_s=t_ns * 1e-9, alpha_per_s=0.01,
                        omega_rad_s=2.1, params=np.array([0.05, 0.0, 0.0, 0.025]),
                        rest_x_m=0.2 * ball, rest_y_m=0.0, covariance=np.eye(4) * 1e-8,
                        residual_rms_m=1e-4, n_measurements=30, first_time_s=t_ns * 1e-9 - 1.0,
                        last_time_s=t_ns * 1e-9)
        model_to_msg(m, est.models.add())
    return est


def _field(*found: bool, out_of_view: int | None = None) -> Any:
    """A stand-in FieldResult: ball i found or not (status_after reads only its balls)."""
    return SimpleNamespace(balls=[
        SimpleNamespace(index=i, found=f, mode="out_of_view" if i == out_of_view else "search")
        for i, f in enumerate(found)])


def test_the_background_brings_the_maps_and_rest_pixels() -> None:
    session, logged = _session()
    assert not session.has_background and session.maps is None
    bg = camera().background()
    session.set_background(bg)
    assert session.has_background and session.tracker.has_background
    assert session.maps is not None and len(session.maps) == 2
    assert logged == [("info", f"background {bg.shape[1]}x{bg.shape[0]} received")]
    bg[:] = 0                                         # the session took a copy
    assert session.tracker.process(camera().background(), 0.0).flags == 0


def test_without_the_estimator_or_a_calibration_there_are_no_maps(tmp_path: Any) -> None:
    session, _ = _session(use_estimator=False)
    session.set_background(camera().background())
    assert session.maps is None
    session, logged = _session(calibration=tmp_path / "missing.toml")
    session.set_background(camera().background())
    assert session.maps is None and session.has_background
    assert logged[-1][0] == "warning"
    assert logged[-1][1].endswith("; predicting from the tracker's own fields")


def test_the_prediction_is_the_model_of_two_fields_ago_as_a_pixel() -> None:
    session, _ = _session()
    bg = camera().background()
    session.set_background(bg)
    assert session.predict(0, 1.0) is None             # no model yet
    session.add_estimate(_estimate(1_000_000_000))
    session.process(bg, 1_000_000_000, 0)             # too new for this field
    assert session.models == {}
    session.process(bg, 1_040_000_000, 1)             # a field (40 ms) later: still too new
    assert session.models == {}
    session.process(bg, 1_080_000_000, 2)             # two fields later: usable
    assert set(session.models) == {0, 1} and session.compute_us > 0.0
    m = session.models[1]
    x, y = position_at(m, 1.08)
    cal = session.maps[1].calibration                  # type: ignore[index]
    assert session.predict(1, 1.08) == session.maps[1].pixel(  # type: ignore[index]
        x - cal.rest_x_m, y - cal.rest_y_m)
    assert session.predict(2, 1.08) is None            # no such ball
    session.new_trial()
    assert session.models == {} and not session.history


def test_a_field_the_tracker_cannot_use_is_a_value_error() -> None:
    session, _ = _session()
    with pytest.raises(ValueError, match="before set_background"):
        session.process(np.zeros((270, 350), np.uint8), 0, 3)
    session.set_background(camera().background())
    with pytest.raises(ValueError, match="^field 7: "):
        session.process(np.zeros((10, 10), np.uint8), 0, 7)


def test_a_ball_missing_for_seconds_makes_the_status_say_so() -> None:
    clock = Clock()
    session, _ = _session(clock=clock)
    bg = camera().background()
    session.set_background(bg)
    empty = session.process(bg, 0, 0)                  # the tracker finds no ball in it
    assert session.status_after(empty) is None         # missing since now
    clock.now_s += NOT_FOUND_STATUS_AFTER_S
    assert session.status_after(empty) is None         # not longer than that yet
    clock.now_s += 0.01
    assert session.status_after(empty) == "searching: ball 1, 2 not found"
    assert session.status_after(_field(True, False)) == "searching: ball 2 not found"
    assert session.status_after(_field(True, True)) == "ok"
    assert session.status_after(_field(False, True)) is None     # the timer starts again
    assert session.status_after(_field(True, False, out_of_view=1)) == "ok"


class _Session:
    def __init__(self, replies: list[Any] | None = None, error: bool = False) -> None:
        self.replies, self.error, self.asked = replies or [], error, []

    def get(self, key: str, timeout: float) -> list[Any]:
        self.asked.append((key, timeout))
        if self.error:
            raise zenoh.ZError("no route")
        return self.replies


def test_a_background_query_without_an_answer_leaves_the_session_waiting() -> None:
    session, logged = _session()
    not_yet = type("Reply", (), {"ok": None})()
    bus = _Session([not_yet])
    session.query_background(bus, "ss/camera/cam0/background")
    assert not session.has_background and logged == []
    assert bus.asked == [("ss/camera/cam0/background", 1.0)]
    session.query_background(_Session(error=True), "k")
    assert not session.has_background
    assert logged == [("warning", "background query failed: no route")]
