"""``source = "log"``: the camera fields of a recorded run, played again as a camera would.

The fields of ss/camera/NAME/frames in a run's log (any of its segment files names the
log; swingstrike.logs), with their pixels put back (the recorder writes them once, in the
image topic), are delivered at their recorded pace (``speed`` times faster) and stamped on
this machine's clock: the first field now, every other one its recorded interval later. The
pipeline downstream cannot tell them from a live camera's, so a lab can run the tracker,
estimator and planner of today on the fields of any earlier run. (``swingstrike replay``
instead republishes a log's messages as they were, times and all.)
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swingstrike.grabber.sources import Deliver, Report, SourceError, ThreadedSource
from swingstrike.msgs import Frame
from swingstrike.runtime import topics


@dataclass(frozen=True)
class LogSourceConfig:
    """Which log, which camera's fields, how fast (1.0: as recorded), and whether to start
    again from the first field when the last has played."""

    log: str
    camera: str = "cam0"
    speed: float = 1.0
    loop: bool = False


class LogSource(ThreadedSource):
    """Plays the recorded fields of one camera (see the module docstring)."""

    THREAD_NAME = "log-source"

    def __init__(self, config: LogSourceConfig, deliver: Deliver, report: Report) -> None:
        from swingstrike.logs.merged import scan_log
        from swingstrike.logs.reader import FRAME_SCHEMA
        from swingstrike.logs.segments import LogError

        if not config.speed > 0:
            raise SourceError(f"log source: speed must be > 0, got {config.speed}")
        super().__init__(deliver, report)
        self.config = config
        self.fields = 0
        topic = topics.FRAMES.format(camera=config.camera)
        try:
            self.scan = scan_log(Path(config.log))
        except LogError as exc:
            raise SourceError(f"log source: {exc}") from None
        self._channels = [cid for cid, ch in self.scan.channels.items() if ch.topic == topic
                          and (s := self.scan.schema_of(ch)) is not None
                          and s.name == FRAME_SCHEMA]
        if not self._channels:
            raise SourceError(f"log source: {config.log} has no fields of camera "
                              f"{config.camera} ({topic})")

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                played = self._play_once()
                if self._stop.is_set():
                    return
                if not self.config.loop or played == 0:
                    self.status = f"log ended after {self.fields} fields"
                    self._report("warning", self.status)
                    return
        except Exception as exc:  # noqa: BLE001 - reported, never a crash of the grabber
            self.status = f"source failed: {exc}"
            self._report("error", self.status)

    def _play_once(self) -> int:
        """Deliver every recorded field once, paced; the number delivered."""
        from swingstrike.logs.frames import iter_restored

        played = 0
        t0_ns = first_ns = None
        for _, msg in iter_restored(self.scan, self._channels):
            if self._stop.is_set():
                break
            frame = Frame.FromString(msg.data)
            h = frame.header
            if frame.encoding != "mono8" or len(frame.data) != h.width * h.height or not h.width:
                self._report("warning", f"recorded field {h.seq} has no pixels; skipped")
                continue
            if t0_ns is None:
                t0_ns, first_ns = time.monotonic_ns(), h.exposure_ns
            due_ns = t0_ns + int((h.exposure_ns - first_ns) / self.config.speed)
            while (wait_s := (due_ns - time.monotonic_ns()) * 1e-9) > 0:
                if self._stop.wait(min(wait_s, 0.05)):
                    return played
            self.status = "ok"
            self._deliver(np.frombuffer(frame.data, dtype=np.uint8).reshape(h.height, h.width),
                          due_ns)
            played += 1
            self.fields += 1
        return played
