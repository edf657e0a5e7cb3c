"""No pipeline process may read the simulator's ground truth."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from swingstrike.runtime import topics
from swingstrike.runtime.config import BusConfig, ProcessConfig
from swingstrike.runtime.node import EvaluationOnly, Node

from conftest import free_port

PROCS = Path(__file__).resolve().parents[2] / "procs"
PIPELINE = ("grabber", "tracker", "estimator", "planner", "sequencer")
EVALUATION = {"recorder", "experiment", "scene"}


@pytest.mark.parametrize("key", [topics.TRUTH, "ss/sim/*", "ss/sim/**", "ss/**"])
def test_pipeline_node_cannot_subscribe_to_truth(key: str) -> None:
    node = Node(ProcessConfig(name="probe", module="x"),
                BusConfig(hub=f"tcp/127.0.0.1:{free_port()}"), install_signal_handlers=False)
    try:
        with pytest.raises(EvaluationOnly):
            node.subscribe(key, object, lambda m: None)  # type: ignore[arg-type]
        node.subscribe("ss/tracker/observations", object, lambda m: None)  # allowed
    finally:
        node.close()


def test_only_evaluation_processes_are_marked_evaluation() -> None:
    """Every process module: evaluation only in the recorder, the experiment and the scene."""
    found = []
    for path in sorted(PROCS.glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and any(
                    kw.arg == "evaluation" and isinstance(kw.value, ast.Constant) and kw.value.value
                    for kw in node.keywords):
                found.append(path.stem)
            if (isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "EVALUATION"
                                                     for t in node.targets)
                    and isinstance(node.value, ast.Constant) and node.value.value):
                found.append(path.stem)
        if path.stem in PIPELINE:
            assert "TRUTH" not in path.read_text(), f"{path.name} mentions the truth topic"
    assert set(found) <= EVALUATION, found
    assert "recorder" in found
