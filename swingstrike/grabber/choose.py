"""Which camera source the grabber reads: the one its ``source`` param names, opened.

The simulated stand's camera cable (``"sim"``), an OpenCV device, video file or image folder
(``"opencv"``) or the fields of a recorded log (``"log"``, imported only when chosen: it
reads MCAP).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from swingstrike.grabber.sources import (CameraSource, Deliver, OpenCVSource,
                                         OpenCVSourceConfig, Report, SimCableSource,
                                         SourceError)
from swingstrike.runtime import topics
from swingstrike.runtime.params import field_default

SOURCES = ("sim", "opencv", "log")


def opencv_default(name: str) -> object:
    """The default of OpenCVSourceConfig's field ``name`` (the grabber's params share them)."""
    return field_default(OpenCVSourceConfig, name)


def open_source(params: Mapping[str, Any], deliver: Deliver, subscribe: Callable[..., Any],
                count_drops: Callable[[int], None], report: Report) -> CameraSource:
    """The source ``params["source"]`` names (the grabber's checked params), delivering to
    ``deliver``; ``subscribe`` and ``count_drops`` serve the sim cable, ``report(level,
    text)`` the others. SourceError when the log source has no log to play."""
    if params["source"] == "sim":
        return SimCableSource(topics.SIM_CAMERA.format(camera=params["camera"]), deliver,
                              subscribe, count_drops)
    if params["source"] == "log":
        from swingstrike.grabber.log_source import LogSource, LogSourceConfig

        if not params["log"]:
            raise SourceError("source = \"log\" needs grabber.log, the log to play")
        return LogSource(LogSourceConfig(log=params["log"], camera=params["camera"],
                                         speed=params["log_speed"], loop=params["loop"]),
                         deliver, report)
    cfg = OpenCVSourceConfig(**{k: (str(v) if k == "device" else v) for k, v in params.items()
                                if k in OpenCVSourceConfig.__dataclass_fields__})
    return OpenCVSource(cfg, deliver, report)
