"""The stand calibration file (written by ``swingstrike calibrate``, read by the pipeline)."""

from __future__ import annotations

import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

from swingstrike.camera_model import CameraGeometry
from swingstrike.estimation.pseudo import BallCalibration
from swingstrike.resources import default_calibration
from swingstrike.stand import CameraMount



class CalibrationFileError(ValueError):
    """A calibration file that is missing or incomplete; says what to do."""


def camera_geometry(mount: CameraMount, path: str | Path | None = None,
                    width_px: int | None = None, height_px: int | None = None) -> CameraGeometry:
    """The image geometry of the stand's camera ``mount`` with the optical axis position the
    calibration at ``path`` found (none found: the axis at the stand origin); ``width_px``,
    ``height_px``: the size of the fields the camera actually sends (default: the mount's)."""
    path = Path(path) if path else default_calibration()
    try:
        cal = tomllib.loads(path.read_text()).get("calibration", {})
    except (FileNotFoundError, tomllib.TOMLDecodeError):
        cal = {}
    return CameraGeometry.of(mount, axis_x_m=float(cal.get("axis_x_m", 0.0)),
                             axis_y_m=float(cal.get("axis_y_m", 0.0)),
                             width_px=width_px, height_px=height_px)


def load_calibration(path: str | Path | None = None) -> tuple[BallCalibration, ...]:
    """One BallCalibration per ball from a calibration TOML (default: the user's own, from
    the last ``swingstrike calibrate``, else the packaged one; see swingstrike.resources)."""
    path = Path(path) if path else default_calibration()
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CalibrationFileError(f"calibration file not found: {path} (make one with "
                                   "`swingstrike calibrate LOG.mcap -o FILE`)") from None
    except tomllib.TOMLDecodeError as exc:
        raise CalibrationFileError(f"{path}: not valid TOML: {exc}") from None
    cal = raw.get("calibration", raw)
    balls = cal.get("ball", [])
    if len(balls) != 2:
        raise CalibrationFileError(f"{path}: expected 2 [[calibration.ball]] tables, "
                                   f"found {len(balls)}")
    known = {f.name for f in fields(BallCalibration)}
    out = []
    for i, b in enumerate(balls):
        values: dict[str, Any] = {k: v for k, v in b.items() if k in known}
        for shared in ("k_m_per_mm", "phi_rad", "depth_m"):
            if shared in cal and shared not in values:
                values[shared] = cal[shared]
        if cal.get("mean_alpha") and "alpha_mean_per_s" in cal:
            values["alpha_per_s"] = cal["alpha_mean_per_s"]
        try:
            out.append(BallCalibration(**values))
        except (TypeError, ValueError) as exc:
            raise CalibrationFileError(f"{path}: ball {i + 1}: {exc}") from None
    return tuple(out)
