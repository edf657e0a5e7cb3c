"""What the simulated stand builds from the stand file: its camera."""

from __future__ import annotations

from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from swingstrike.sim.camera import CameraConfig
from swingstrike.stand import CameraMount, StandError, parse_stand, read_stand_toml


def camera_config(stand_path: Path | None, overrides: dict[str, Any] | None = None) -> CameraConfig:
    """The simulated camera of a stand file: the stand description's camera mount with the
    simulated sensor's settings of its [camera] table (any other CameraConfig field: an
    unknown key there is refused), then ``overrides`` (any field)."""
    raw, where = read_stand_toml(stand_path)
    mount = parse_stand(raw, where).camera
    mounting = {f.name for f in fields(CameraMount)}
    sensor_keys = {f.name for f in fields(CameraConfig)} - mounting
    table = raw.get("camera", {})
    unknown = sorted(set(table) - mounting - sensor_keys)
    if unknown:
        raise StandError(f"{where} [camera]: unknown key(s) {', '.join(unknown)} (valid: the "
                         f"mount's {', '.join(sorted(mounting))}; the simulated sensor's "
                         f"{', '.join(sorted(sensor_keys))})")
    sensor = {k: (tuple(v) if isinstance(v, list) else v) for k, v in table.items()
              if k in sensor_keys}
    try:
        return replace(CameraConfig.of(mount, **sensor), **(overrides or {}))
    except (TypeError, ValueError) as exc:
        raise StandError(f"{where} [camera]: {exc}") from None
