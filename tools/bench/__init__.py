"""``swingstrike bench``: every speed and accuracy figure of the project, measured in one run.

Stages run one after the other on this machine; each returns plain figures. Latencies are
also shown as a ratio to the zenoh floor measured in the same run, since the machine (and its
load) sets what "fast" means. ``--json FILE`` writes everything.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table


def _stage_floor(quick: bool) -> dict[str, Any]:
    from swingstrike.tools.bench.floor import bench_floor

    return bench_floor(count=150 if quick else 400)


STAGES: dict[str, tuple[str, Callable[[bool], dict[str, Any]]]] = {
    "floor": ("zenoh floor: raw one-way latency between two processes", _stage_floor),
}


def register(name: str, title: str, fn: Callable[[bool], dict[str, Any]]) -> None:
    """Add a stage (called by the modules that own the figures)."""
    STAGES[name] = (title, fn)


def _load_stages() -> None:
    """Import the stage providers that exist; a missing part is reported, not fatal."""
    import importlib

    for mod in ("swingstrike.tools.bench.stages",):
        try:
            importlib.import_module(mod)
        except ImportError as exc:
            print(f"bench: stages from {mod} unavailable: {exc}")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _flatten(prefix: str, obj: Any, out: dict[str, Any]) -> None:
    if isinstance(obj, dict):
        for k, v in obj.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = obj


def run_bench(only: list[str] | None, quick: bool, json_path: Path | None,
              console: Console) -> int:
    _load_stages()
    names = only or list(STAGES)
    unknown = [n for n in names if n not in STAGES]
    if unknown:
        console.print(f"[bold red]error:[/] unknown stage(s) {', '.join(unknown)}; "
                      f"have: {', '.join(STAGES)}")
        return 2
    results: dict[str, Any] = {"machine": {"python": platform.python_version(),
                                           "platform": platform.platform(),
                                           "cpus": __import__("os").cpu_count(),
                                           "when": time.strftime("%Y-%m-%d %H:%M:%S")}}
    failed = []
    for name in names:
        title, fn = STAGES[name]
        console.print(f"[bold]bench[/] {name}: {title} ...")
        t0 = time.monotonic()
        try:
            results[name] = fn(quick)
        except Exception as exc:  # noqa: BLE001 - one broken stage must not hide the others
            console.print(f"[bold red]  {name} failed:[/] {type(exc).__name__}: {exc}")
            results[name] = {"error": f"{type(exc).__name__}: {exc}"}
            failed.append(name)
            continue
        console.print(f"  done in {time.monotonic() - t0:.1f} s")
    floor = results.get("floor", {}).get("zenoh_8B", {}).get("p50_us")
    for name in names:
        if name == "machine" or "error" in results.get(name, {}):
            continue
        if isinstance(results[name].get("table"), str):
            # a stage that lays out its own table (the CPU budget: one column per rate)
            console.print(f"[bold]{name}: {STAGES[name][0]}[/]")
            console.print(results[name]["table"], markup=False, highlight=False)
            continue
        flat: dict[str, Any] = {}
        _flatten("", results[name], flat)
        table = Table(title=f"{name}: {STAGES[name][0]}", title_justify="left")
        table.add_column("figure")
        table.add_column("value", justify="right")
        table.add_column("x floor (8 B p50)", justify="right")
        for k, v in flat.items():
            ratio = ""
            if floor and isinstance(v, (int, float)) and k.endswith("_us") and "p" in k:
                ratio = f"{v / floor:.2f}"
            table.add_row(k, _fmt(v), ratio)
        console.print(table)
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(results, indent=2, default=float))
        console.print(f"wrote {json_path}")
    return 1 if failed else 0
