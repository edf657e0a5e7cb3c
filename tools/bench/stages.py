"""The stages of ``swingstrike bench``, each provided by the part that owns the figures."""

from __future__ import annotations

from typing import Any

from swingstrike.tools.bench import register


def _sim(quick: bool) -> dict[str, Any]:
    from swingstrike.tools.bench.sim import bench_sim

    return bench_sim()


def _tracker(quick: bool) -> dict[str, Any]:
    from swingstrike.tools.bench.vision import bench_tracker

    return bench_tracker(n_fields=120 if quick else 250)


def _estimator(quick: bool) -> dict[str, Any]:
    from swingstrike.tools.bench.estimation import bench_estimator

    return bench_estimator(trials=6 if quick else 20)


def _arm(quick: bool) -> dict[str, Any]:
    from swingstrike.tools.bench.arm import bench_arm

    return bench_arm()


def _planner(quick: bool) -> dict[str, Any]:
    from swingstrike.tools.bench.planning import bench_planner

    return bench_planner()


def _loop(quick: bool) -> dict[str, Any]:
    from swingstrike.tools.bench.loop import bench_loop

    return bench_loop(quick)


def _sequencer(quick: bool) -> dict[str, Any]:
    from swingstrike.tools.bench.loop import measure_setpoint_jitter

    return measure_setpoint_jitter(4.0 if quick else 8.0)


def _budget(quick: bool) -> dict[str, Any]:
    from swingstrike.tools.bench.budget import bench_budget

    return bench_budget(quick)


def _isolation(quick: bool) -> dict[str, Any]:
    from swingstrike.tools.bench.realtime import bench_isolation

    return bench_isolation(quick)


def _load(quick: bool) -> dict[str, Any]:
    from swingstrike.tools.bench.realtime import bench_load

    return bench_load(quick)


register("budget", "CPU per process, drops, per-hop latency and the world's lag of the whole "
                   "stand at 25-1000 fields/s", _budget)
register("isolation", "tracker latency with the planner idle and running its heaviest search",
         _isolation)
register("load", "operation 1 campaign quiet and beside two busy processes", _load)
register("sim", "simulated stand: speed and integrator accuracy", _sim)
register("tracker", "tracker compute per field and accuracy against the projected truth", _tracker)
register("estimator", "prediction accuracy (linear vs nonlinear), update and calibration cost",
         _estimator)
register("arm", "PUMA-560 kinematics and strike-trajectory planning cost", _arm)
register("planner", "strike planning time per re-plan", _planner)
register("loop", "live vision loop: exposure -> observation at a subscriber, drops, recorder cost",
         _loop)
register("sequencer", "setpoint period jitter of the arm sequencer (real processes)", _sequencer)
