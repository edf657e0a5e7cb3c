"""launch.toml -> typed configuration objects (bus, supervisor, per-process settings)."""

from __future__ import annotations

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
    max_restarts: int = 5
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
        if f.type in ("float", "int") and not isinstance(v, (int, float)):
            raise LaunchError(f"{where}: {f.name} must be a number, got {v!r}")
    return obj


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
        if p.stop_timeout_s <= 0 or p.backoff_s < 0 or p.max_restarts < 0:
            raise LaunchError(f"{where}: stop_timeout_s must be > 0, backoff_s and "
                              "max_restarts >= 0")
        procs.append(p)
    unknown = sorted(set(raw) - {"bus", "supervisor", "cores", "defaults", "process", "stand"})
    if unknown:
        raise LaunchError(f"{path}: unknown table(s) {', '.join(unknown)}")
    return LaunchConfig(path=path, bus=bus, supervisor=sup, processes=tuple(procs), raw=raw)
