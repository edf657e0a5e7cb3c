"""``swingstrike calibrate``: the stand calibration of the paper's section 7, from a log or live.

Takes 20-30 s of free oscillation of both balls as the tracker saw them (image-plane mm
x', y' per ball over time), fits a, b, alpha, omega per ball by nonlinear least squares on
both image coordinates jointly (swingstrike.estimation.calibrate), derives k and phi from
the two rest images and the tape-measured distance between the rest positions, and writes
the calibration file the estimator and tracker read.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from swingstrike.estimation.calibrate import CalibrationConfig, calibrate_stand
from swingstrike.msgs import BallObservations
from swingstrike.runtime import topics
from swingstrike.sim.config import load_stand_config


class CalibrationInputError(ValueError):
    """Not enough usable oscillation data; the message says what was found."""


Records = list[tuple[np.ndarray, np.ndarray, np.ndarray]]


def _collect(samples: list[tuple[float, BallObservations]], start_s: float | None,
             duration_s: float | None) -> Records:
    per_ball: list[list[tuple[float, float, float]]] = [[], []]
    if not samples:
        raise CalibrationInputError("no tracker observations (ss/tracker/observations)")
    t_first = samples[0][1].exposure_ns * 1e-9
    lo = t_first + (start_s or 0.0)
    hi = lo + duration_s if duration_s else float("inf")
    for _, obs in samples:
        t = obs.exposure_ns * 1e-9
        if not lo <= t <= hi:
            continue
        for b in obs.balls:
            if b.found and b.ball < 2 and b.flags == 0 or (b.found and b.ball < 2 and b.mode == 2):
                per_ball[b.ball].append((t, b.x_mm, b.y_mm))
    records = []
    for i, rows in enumerate(per_ball):
        if len(rows) < 50:
            raise CalibrationInputError(f"ball {i + 1}: only {len(rows)} usable observations "
                                        "(need 20-30 s of free oscillation)")
        a = np.array(rows)
        records.append((a[:, 0], a[:, 1], a[:, 2]))
    span = min(r[0][-1] - r[0][0] for r in records)
    if span < 15.0:
        raise CalibrationInputError(f"only {span:.1f} s of oscillation; the fit needs 20-30 s")
    return records


def observations_from_log(path: Path) -> list[tuple[float, BallObservations]]:
    """Every BallObservations of a log, with its log time."""
    from mcap.reader import make_reader

    out = []
    try:
        with path.open("rb") as f:
            reader = make_reader(f)
            for _schema, _channel, message in reader.iter_messages(topics=[topics.OBSERVATIONS]):
                out.append((message.log_time * 1e-9, BallObservations.FromString(message.data)))
    except FileNotFoundError:
        raise CalibrationInputError(f"log not found: {path}") from None
    except Exception as exc:  # noqa: BLE001 - a corrupt log is a user-facing error
        if not out:
            raise CalibrationInputError(f"{path}: cannot read the log ({exc})") from None
    return out


def observations_live(hub: str, duration_s: float, console: Console) -> list[tuple[float, BallObservations]]:
    """Collect observations from a running stand for ``duration_s``."""
    from swingstrike.runtime.bus import MalformedMessage, decode, open_session
    from swingstrike.runtime.config import BusConfig

    out: list[tuple[float, BallObservations]] = []
    lock = threading.Lock()

    def on_sample(sample: Any) -> None:
        try:
            msg = decode(sample, BallObservations)
        except MalformedMessage:
            return
        with lock:
            out.append((time.monotonic(), msg))

    with open_session(BusConfig(hub=hub)) as session:
        sub = session.declare_subscriber(topics.OBSERVATIONS, on_sample)
        t0 = time.monotonic()
        while time.monotonic() - t0 < duration_s:
            time.sleep(1.0)
            console.print(f"  {time.monotonic() - t0:4.0f} s: {len(out)} fields", end="\r")
        sub.undeclare()
    console.print()
    return out


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def write_calibration(path: Path, table: dict[str, Any], header: str) -> None:
    """Write ``{'calibration': {..., 'ball': [...]}}`` as TOML."""
    lines = [f"# {line}" for line in header.splitlines()] + ["", "[calibration]"]
    balls = table.get("ball", [])
    for k, v in table.items():
        if k != "ball":
            lines.append(f"{k} = {_toml_value(v)}")
    for b in balls:
        lines += ["", "[[calibration.ball]]"] + [f"{k} = {_toml_value(v)}" for k, v in b.items()]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def run_calibrate(log: Path | None, out: Path, *, live_hub: str | None, duration_s: float,
                  start_s: float, tape_m: float, stand: Path | None, console: Console,
                  rest1_m: tuple[float, float] | None = None) -> int:
    try:
        if log is not None:
            samples = observations_from_log(log)
            source = str(log)
        else:
            console.print(f"collecting {duration_s:g} s of observations from the stand ...")
            samples = observations_live(live_hub or "tcp/127.0.0.1:7447", duration_s, console)
            source = "live"
        records = _collect(samples, start_s if log else None, duration_s if log else None)
    except CalibrationInputError as exc:
        console.print(f"[bold red]error:[/] {exc}")
        return 2
    stand_cfg = load_stand_config(stand)
    if rest1_m is None:
        rest1_m = tuple(stand_cfg.balls[0].rest_position_m[:2])  # type: ignore[assignment]
    quad = tuple(b.quadratic_drag_kg_m / b.mass_kg for b in stand_cfg.balls)
    cfg = CalibrationConfig.of_stand(stand_cfg.description, tape_distance_m=tape_m,
                                     quad_drag_per_m=quad)
    t0 = time.perf_counter()
    result = calibrate_stand(records, cfg)
    fit_s = time.perf_counter() - t0
    table = Table(title=f"stand calibration from {source}")
    for col in ("ball", "samples", "span s", "a mm", "b mm", "alpha 1/s", "omega0 rad/s",
                "resid px", "rest x m", "rest y m"):
        table.add_column(col, justify="right")
    for i, f in enumerate(result.balls):
        table.add_row(str(i + 1), str(f.n), f"{f.duration_s:.1f}",
                      f"{result.rest_image_mm[i][0]:.4f}", f"{result.rest_image_mm[i][1]:.4f}",
                      f"{result.alpha_per_s[i]:.5f}", f"{result.omega0_rad_s[i]:.6f}",
                      f"{result.residual_rms_px[i]:.3f}", f"{result.rest_xy_m[i][0]:.4f}",
                      f"{result.rest_xy_m[i][1]:.4f}")
    console.print(table)
    console.print(f"k = {result.k_m_per_mm:.6f} m per image mm (+-{result.sigma_k_m_per_mm:.1e}), "
                  f"phi = {np.degrees(result.phi_rad):.4f} deg (+-{np.degrees(result.sigma_phi_rad):.1e})")
    console.print(f"omega agreement between the balls: {result.omega_rel_diff:.2e} relative "
                  f"({result.omega_agree_digits} significant digits; the paper tuned to 4)")
    console.print(f"fit time {fit_s:.3f} s")
    # Tie the image to the stand frame: the rest position of ball 1 measured in the stand
    # frame (the paper brings the gripper to it) fixes where the optical axis is.
    table_out = result.to_toml_dict()
    dx = rest1_m[0] - result.rest_xy_m[0][0]
    dy = rest1_m[1] - result.rest_xy_m[0][1]
    table_out["axis_x_m"], table_out["axis_y_m"] = dx, dy
    table_out["rest1_measured_m"] = list(rest1_m)
    for b in table_out["ball"]:
        b["rest_x_m"] += dx
        b["rest_y_m"] += dy
    console.print(f"optical axis at ({dx * 1e3:+.2f}, {dy * 1e3:+.2f}) mm in the stand frame "
                  f"(from ball 1's measured rest position {rest1_m})")
    header = (f"Stand calibration (paper section 7), written by `swingstrike calibrate` from "
              f"{Path(source).name if log else 'a live stand'}.\n"
              f"k and phi from the rest images and the tape distance {tape_m} m between rest positions.")
    write_calibration(out, table_out, header)
    console.print(f"wrote {out}")
    return 0
