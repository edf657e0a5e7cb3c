"""A campaign's summary (swingstrike.evaluation.summary): counts, statistics, the log line
and the JSON file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swingstrike.evaluation.summary import SIM_BEHIND_S, summarize, summary_line, write_summary
from swingstrike.evaluation.trials import Trial


def _trials() -> list[Trial]:
    return [Trial(index=1, seed=1, operation="target", success=True, outcome_s=4.0,
                  strike_time_error_s=0.01, strike_position_error_m=0.003),
            Trial(index=2, seed=2, operation="target", failure_mode="no strike (out of reach)",
                  outcome_s=15.0, sim_lag_max_s=2 * SIM_BEHIND_S),
            Trial(index=3, seed=3, operation="target", failure_mode="void: world behind real "
                  "time (50 ms), else a success", outcome_s=3.0, sim_lag_max_s=0.05,
                  strike_time_error_s=-0.03, strike_position_error_m=0.005),
            Trial(index=4, seed=4, operation="target")]          # never concluded


def test_the_summary_counts_the_concluded_trials() -> None:
    s = summarize(_trials(), "target", 1)
    assert list(s)[:6] == ["operation", "trials", "successes", "success_rate",
                           "failures_by_mode", "seed"]
    assert (s["trials"], s["successes"]) == (3, 1)
    assert s["success_rate"] == pytest.approx(1 / 3)
    assert s["failures_by_mode"] == {"no strike": 1, "void: world behind real time": 1}
    assert (s["trials_world_late"], s["trials_void"], s["setpoints_late"]) == (2, 1, 0)
    assert s["world_lag_max_s"] == 0.05
    assert s["strike_time_error_s"] == {"n": 2, "mean": pytest.approx(-0.01),
                                        "std": pytest.approx(0.02), "p50": pytest.approx(-0.01),
                                        "max_abs": pytest.approx(0.03)}
    assert [t["index"] for t in s["per_trial"]] == [1, 2, 3]


def test_no_trial_gives_an_empty_summary() -> None:
    s = summarize([], "ball", 7)
    assert s["success_rate"] == 0.0 and s["world_lag_max_s"] == 0.0
    assert s["strike_time_error_s"] is None and s["per_trial"] == []
    assert summary_line(s).level == "info"


def test_the_line_is_an_error_when_a_trial_was_void(tmp_path: Path) -> None:
    s = summarize(_trials(), "target", 1)
    line = summary_line(s)
    assert line.level == "error"
    assert line.text.startswith("target: 1/3 succeeded (33%); failures {'no strike': 1, ")
    assert "50.0 ms behind real time, 2 trial(s) with an output more than 5 ms late" in line.text
    assert line.text.endswith(", 1 trial(s) VOID (world behind by more than 40 ms or a "
                              "setpoint after its moment)")
    path = tmp_path / "deep" / "summary.json"
    write_summary(path, s)
    assert json.loads(path.read_text()) == json.loads(json.dumps(s))
    assert path.read_text() == json.dumps(s, indent=2)
