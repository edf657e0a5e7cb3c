"""The segment files of a run's log.

A run's log is one or more segment files in the run directory: ``<run-id>.mcap``, then
``<run-id>.1.mcap``, ``<run-id>.2.mcap``, ... when the recorder was restarted during the run
(a restarted recorder never overwrites what its predecessor wrote; swingstrike.logs.writer).
:func:`segment_path` names them and :func:`find_segments` finds them; every tool that reads
a run's log goes through these.
"""

from __future__ import annotations

import glob
import re
from pathlib import Path


class LogError(ValueError):
    """A log that cannot be used as asked; the message is one line naming the file and why."""


# -- the segment files of a run's log ------------------------------------------------------------

LOG_SUFFIX = ".mcap"
RECOVERED_SUFFIX = ".recovered.mcap"   # what `log recover` writes beside a log
# <run-id>.<index>.mcap, index 1, 2, ...: a segment after the first
_LATER_SEGMENT = re.compile(r"(?P<run>.+)\.(?P<index>[1-9][0-9]*)\.mcap")


def segment_path(run_dir: str | Path, run_id: str, index: int) -> Path:
    """Where segment ``index`` of run ``run_id``'s log goes in ``run_dir``.

    Segment 0 is ``<run-id>.mcap``; segment N >= 1 (a restarted recorder's) is
    ``<run-id>.N.mcap``. Raises ValueError for an empty run id, one with a path separator,
    or a negative index.
    """
    if not run_id or "/" in run_id or run_id in (".", ".."):
        raise ValueError(f"run id must be a plain file name stem, got {run_id!r}")
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise ValueError(f"segment index must be an integer >= 0, got {index!r}")
    name = f"{run_id}{LOG_SUFFIX}" if index == 0 else f"{run_id}.{index}{LOG_SUFFIX}"
    return Path(run_dir) / name


def _later_segment_of(path: Path) -> tuple[str, int] | None:
    """(run id, index) when ``path`` is segment N >= 1 of a run whose first segment exists."""
    m = _LATER_SEGMENT.fullmatch(path.name)
    if m is None or not (path.parent / f"{m['run']}{LOG_SUFFIX}").is_file():
        return None
    return m["run"], int(m["index"])


def find_segments(path: str | Path) -> list[Path]:
    """The files of the log at ``path``, in recording order (segment index).

    - ``<run-id>.mcap``: it and every ``<run-id>.N.mcap`` beside it (N = 1, 2, ...).
    - a directory: the log of the one run in it (its ``<run-id>.mcap`` and segments); a
      LogError when it holds no log or the logs of several runs.
    - ``<run-id>.N.mcap`` whose ``<run-id>.mcap`` exists: that segment alone (asked for by name).
    - any other path: just that file (whether it exists is the reader's to say).
    """
    path = Path(path)
    if path.is_dir():
        firsts = sorted(p for p in path.glob(f"*{LOG_SUFFIX}")
                        if p.is_file() and not p.name.endswith(RECOVERED_SUFFIX)
                        and _later_segment_of(p) is None)
        if not firsts:
            raise LogError(f"{path}: no MCAP log (<run-id>{LOG_SUFFIX}) in this directory")
        if len(firsts) > 1:
            names = ", ".join(p.name for p in firsts[:5]) + (", ..." if len(firsts) > 5 else "")
            raise LogError(f"{path} holds the logs of {len(firsts)} runs ({names}); "
                           "give one of them")
        path = firsts[0]
    if path.suffix != LOG_SUFFIX or _later_segment_of(path) is not None:
        return [path]
    run_id = path.name[: -len(LOG_SUFFIX)]
    later: dict[int, Path] = {}
    for p in path.parent.glob(f"{glob.escape(run_id)}.*{LOG_SUFFIX}"):
        m = _LATER_SEGMENT.fullmatch(p.name)
        if m is not None and m["run"] == run_id and p.is_file():
            later[int(m["index"])] = p
    return [path, *(later[i] for i in sorted(later))]


def resolve_log(path: str | Path) -> Path:
    """The first file of the log at ``path`` (a directory: its run's ``<run-id>.mcap``)."""
    return find_segments(path)[0]


