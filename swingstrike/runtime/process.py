"""The common ``main`` of every process: launch.toml -> Node -> setup -> spin -> close."""

from __future__ import annotations

import argparse
import gc
import json
import sys
from collections.abc import Callable, Sequence
from typing import Any

from swingstrike.runtime.config import LaunchError, load_launch
from swingstrike.runtime.node import Node

Setup = Callable[[Node, dict[str, Any]], Any]


def process_main(setup: Setup, argv: Sequence[str] | None = None, *,
                 evaluation: bool = False) -> int:
    """Parse ``--launch FILE --name NAME [--run-dir DIR --run-id ID]``, build the node, run setup.

    ``setup(node, params)`` wires the process (subscriptions, timers) and may return an
    object with a ``close()`` that is called before the session closes. Exit status: 0 on
    a clean stop, 2 on a configuration error, 1 when setup fails.
    """
    parser = argparse.ArgumentParser()
    parser.add_argument("--launch", required=True, help="launch.toml")
    parser.add_argument("--name", required=True, help="this process's [process.NAME]")
    parser.add_argument("--run-dir", default=".", help="where this run's files go")
    parser.add_argument("--run-id", default="run", help="this run's name (log file stem)")
    parser.add_argument("--param", action="append", default=[], metavar="KEY=JSON",
                        help="override one of the process's params (value as JSON)")
    args = parser.parse_args(argv)
    try:
        launch = load_launch(args.launch)
        settings = launch.process(args.name)
    except LaunchError as exc:
        print(f"ERROR   {exc}", file=sys.stderr)
        return 2
    params = dict(settings.params)
    for item in args.param:
        key, sep, value = item.partition("=")
        if not sep or not key:
            print(f"ERROR   --param {item!r}: expected KEY=VALUE", file=sys.stderr)
            return 2
        try:
            params[key] = json.loads(value)
        except json.JSONDecodeError:
            params[key] = value
    node = Node(settings, launch.bus, run_dir=args.run_dir, run_id=args.run_id,
                evaluation=evaluation)
    node.launch = launch  # type: ignore[attr-defined]
    worker = None
    try:
        try:
            worker = setup(node, params)
        except (LaunchError, ValueError, FileNotFoundError) as exc:
            node.log("error", f"cannot start: {exc}")
            return 2
        # Everything built so far (modules, models, tables) lives as long as the process:
        # move it out of the collector's reach, so that a full collection in the loop scans
        # only what the loop made, a pause of microseconds, not the tens of ms it takes over
        # pinocchio, numpy and the protobuf descriptors (a real-time loop must not stall).
        gc.collect()
        gc.freeze()
        # and what the loop makes is collected while the loop waits, not in its work
        node.collector.take_over()
        node.spin()
        node.spin_once(0.0)  # handle what arrived before the stop
        return 0
    finally:
        node.collector.give_back()
        gc.unfreeze()     # what the process built is garbage now: let the exit collect it
        closer = getattr(worker, "close", None)
        if callable(closer):
            try:
                closer()
            except Exception as exc:  # noqa: BLE001
                node.log("error", f"close failed: {type(exc).__name__}: {exc}")
        node.close()
