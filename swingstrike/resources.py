"""Where swingstrike's files are: the packaged defaults and the per-user data directory.

The packaged defaults live in the package itself (``swingstrike/data``), so an installed
wheel carries them and a checkout uses its own: the default stand (``launch.toml``), the
stand description (``stand.toml``), the shipped calibration (``calibration.toml``) and the
message schemas (``schemas/``). In a checkout, ``data/launch.toml`` and ``data/schemas`` are
links to the top-level ``launch.toml`` and ``schemas/``, so there is one copy of each.
Nothing here looks for a checkout: a module never finds the source tree through its own
file.

What a lab makes on its own stand (the calibration that ``swingstrike calibrate`` fits) is
written to the per-user data directory, never into the installed package:
``$SWINGSTRIKE_DATA_DIR`` if set, else ``$XDG_DATA_HOME/swingstrike``, else
``~/.local/share/swingstrike``.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

CALIBRATION_NAME = "calibration.toml"


def packaged(name: str) -> Path:
    """A packaged default file or folder (``swingstrike/data/NAME``)."""
    path = Path(str(resources.files("swingstrike") / "data" / name))
    if not path.exists():
        raise FileNotFoundError(f"swingstrike's packaged {name} is missing ({path}): "
                                "reinstall swingstrike")
    return path


def default_launch() -> Path:
    """The default stand's launch file."""
    return packaged("launch.toml")


def default_stand() -> Path:
    """The packaged stand description (what a lab measures, plus the simulated world)."""
    return packaged("stand.toml")


def schema_root() -> Path:
    """The folder of the .proto files every message on the bus is defined in."""
    return packaged("schemas")


def user_data_dir() -> Path:
    """The per-user data directory (see the module docstring); not created here."""
    if os.environ.get("SWINGSTRIKE_DATA_DIR"):
        return Path(os.environ["SWINGSTRIKE_DATA_DIR"]).expanduser()
    base = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(base).expanduser() / "swingstrike"


def user_calibration() -> Path:
    """Where ``swingstrike calibrate`` writes unless told otherwise."""
    return user_data_dir() / CALIBRATION_NAME


def default_calibration() -> Path:
    """The calibration the pipeline reads unless told otherwise: the user's own (the last
    ``swingstrike calibrate``) if there is one, else the packaged one."""
    own = user_calibration()
    return own if own.is_file() else packaged(CALIBRATION_NAME)
