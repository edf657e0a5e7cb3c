"""launch.toml -> typed configuration objects (bus, supervisor, per-process settings)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any


class LaunchError(ValueError):
    """launch.toml is missing, unreadable or has an invalid entry; the message says which."""


RESTART_POLICIES = ("never", "on-failure", "always")


@dataclass(frozen=True)
class BusConfig:
    """How every process opens its zenoh session.

    The supervisor's session listens on ``hub``; every other process connects to it and
    learns of the others by gossip, so peers then talk directly (shared memory included).
    """

    hub: str = "tcp/127.0.0.1:7447"
    listen: str = "tcp/127.0.0.1:0"
    multicast_scouting: bool = False
    shared_memory: bool = True
    shm_pool_bytes: int = 32 * 1024 * 1024


@dataclass(frozen=True)
class SupervisorConfig:
    """Supervisor-wide settings."""

    log_dir: str = "logs"
    status_interval_s: float = 1.0
    heartbeat_timeout_s: float = 3.0
    stable_after_s: float = 10.0


@dataclass(frozen=True)
class ProcessConfig:
    """One ``[process.NAME]`` table of launch.toml."""

    name: str
    module: str
    args: tuple[str, ...] = ()
    cores: tuple[int, ...] = ()
    rt_priority: int = 0
    restart: str = "on-failure"
    max_restarts: int = 5           # at most this many restarts ...
    restart_window_s: float = 60.0  # ... within any window this long (s); then it has failed
    backoff_s: float = 0.2
    backoff_max_s: float = 5.0
    required: bool = True
    stop_timeout_s: float = 3.0
    enabled: bool = True
    heartbeat_period_s: float = 1.0
    wait_ready: bool = False        # supervisor waits for its liveliness token before the next
    ends_run: bool = False          # its clean exit ends the run (the experiment controller)
    ready_timeout_s: float = 10.0
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class LaunchConfig:
    """The whole launch file."""

    path: Path
    bus: BusConfig
    supervisor: SupervisorConfig
    processes: tuple[ProcessConfig, ...]
    raw: dict[str, Any]
    stand: Path | None = None       # [stand] file: the run's stand description (None: packaged)

    def process(self, name: str) -> ProcessConfig:
        for p in self.processes:
            if p.name == name:
                return p
        raise LaunchError(f"{self.path}: no process named {name!r} "
                          f"(have: {', '.join(p.name for p in self.processes)})")


def _core_sets(raw: Any, where: str) -> dict[str, tuple[int, ...]]:
    """The ``[cores]`` table: named sets of CPU cores ("vision" = [0], ...)."""
    if not isinstance(raw, dict):
        raise LaunchError(f"{where}: must be a table of name = [core, ...]")
    sets = {}
    for name, cores in raw.items():
        if (not isinstance(cores, list) or not cores
                or not all(isinstance(c, int) and not isinstance(c, bool) and c >= 0
                           for c in cores)):
            raise LaunchError(f"{where}: {name} must be a non-empty list of core numbers "
                              f"(ints >= 0), got {cores!r}")
        sets[name] = tuple(cores)
    return sets


def _resolve_cores(value: Any, sets: dict[str, tuple[int, ...]], where: str) -> Any:
    """A process's ``cores``: a list of core numbers, or the name of a ``[cores]`` set."""
    if isinstance(value, str):
        if value not in sets:
            raise LaunchError(f"{where}: cores = {value!r} names no set of [cores] "
                              f"(have: {', '.join(sets) or 'none'})")
        return list(sets[value])
    return value


def _build(cls: type, table: dict[str, Any], where: str, **extra: Any) -> Any:
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise LaunchError(f"{where}: unknown key(s) {', '.join(unknown)} "
                          f"(valid: {', '.join(k for k in known if k not in extra)})")
    values = dict(table)
    for key in ("args", "cores"):
        if key in values:
            if not isinstance(values[key], list):
                raise LaunchError(f"{where}: {key} must be a list")
            values[key] = tuple(values[key])
    values.update(extra)
    try:
        obj = cls(**values)
    except TypeError as exc:
        raise LaunchError(f"{where}: {exc}") from None
    for f in fields(cls):
        v = getattr(obj, f.name)
        if f.type == "bool" and not isinstance(v, bool):
            raise LaunchError(f"{where}: {f.name} must be true or false, got {v!r}")
        if f.type == "int" and (isinstance(v, bool) or not isinstance(v, int)):
            raise LaunchError(f"{where}: {f.name} must be an integer, got {v!r}")
        if f.type == "float" and (isinstance(v, bool) or not isinstance(v, (int, float))
                                  or not math.isfinite(v)):
            raise LaunchError(f"{where}: {f.name} must be a finite number, got {v!r}")
        if f.type == "str" and not isinstance(v, str):
            raise LaunchError(f"{where}: {f.name} must be a string, got {v!r}")
    return obj


def _check_range(obj: Any, where: str, name: str, *, gt: float | None = None,
                 ge: float | None = None, le: float | None = None) -> None:
    """Refuse ``obj.name`` outside (gt, ...] / [ge, ...] / [..., le], saying what is allowed."""
    v = getattr(obj, name)
    if ((gt is not None and not v > gt) or (ge is not None and not v >= ge)
            or (le is not None and not v <= le)):
        bounds = [f"{op} {b:g}" for op, b in ((">", gt), (">=", ge), ("<=", le)) if b is not None]
        raise LaunchError(f"{where}: {name} must be {' and '.join(bounds)}, got {v!r}")


# Ranges of the [supervisor] and [process.*] numbers: periods and timeouts finite and > 0
# (a period of 0 would make a loop spin), counts >= 0.
_SUPERVISOR_RANGES = {"status_interval_s": {"gt": 0.0, "le": 3600.0},
                      "heartbeat_timeout_s": {"gt": 0.0, "le": 3600.0},
                      "stable_after_s": {"ge": 0.0, "le": 86400.0}}
_PROCESS_RANGES = {"max_restarts": {"ge": 0},
                   "restart_window_s": {"gt": 0.0, "le": 86400.0},
                   "backoff_s": {"ge": 0.0, "le": 3600.0},
                   "backoff_max_s": {"ge": 0.0, "le": 3600.0},
                   "stop_timeout_s": {"gt": 0.0, "le": 3600.0},
                   "heartbeat_period_s": {"gt": 0.0, "le": 60.0},
                   "ready_timeout_s": {"gt": 0.0, "le": 3600.0}}


def load_launch(path: str | Path) -> LaunchConfig:
    """Parse and validate a launch file; raises LaunchError with a one-line reason."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise LaunchError(f"launch file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise LaunchError(f"{path}: not valid TOML: {exc}") from None
    bus = _build(BusConfig, raw.get("bus", {}), f"{path} [bus]")
    sup = _build(SupervisorConfig, raw.get("supervisor", {}), f"{path} [supervisor]")
    for key, bounds in _SUPERVISOR_RANGES.items():
        _check_range(sup, f"{path} [supervisor]", key, **bounds)
    core_sets = _core_sets(raw.get("cores", {}), f"{path} [cores]")
    defaults = raw.get("defaults", {})
    procs = []
    for name, table in raw.get("process", {}).items():
        merged = {**defaults, **table}
        where = f"{path} [process.{name}]"
        if "cores" in merged:
            merged["cores"] = _resolve_cores(merged["cores"], core_sets, where)
        if "module" not in merged:
            raise LaunchError(f"{where}: missing 'module'")
        p = _build(ProcessConfig, merged, where, name=name)
        if p.restart not in RESTART_POLICIES:
            raise LaunchError(f"{where}: restart must be one of {', '.join(RESTART_POLICIES)}, "
                              f"got {p.restart!r}")
        for key, bounds in _PROCESS_RANGES.items():
            _check_range(p, where, key, **bounds)
        if not isinstance(p.params, dict):
            raise LaunchError(f"{where}: params must be a table, got {p.params!r}")
        procs.append(p)
    unknown = sorted(set(raw) - {"bus", "supervisor", "cores", "defaults", "process", "stand"})
    if unknown:
        raise LaunchError(f"{path}: unknown table(s) {', '.join(unknown)}")
    return LaunchConfig(path=path, bus=bus, supervisor=sup, processes=tuple(procs), raw=raw,
                        stand=_stand_file(raw.get("stand", {}), path))


def _stand_file(table: Any, path: Path) -> Path | None:
    """``[stand] file``: the stand description every process of the run reads (a path
    relative to the launch file); unset: the packaged stand."""
    if not isinstance(table, dict) or set(table) - {"file"}:
        raise LaunchError(f"{path} [stand]: only the key 'file' is valid "
                          "(the stand description, relative to this launch file)")
    if "file" not in table:
        return None
    if not isinstance(table["file"], str) or not table["file"]:
        raise LaunchError(f"{path} [stand] file: must be a path, got {table['file']!r}")
    return (path.parent / table["file"]).resolve()
