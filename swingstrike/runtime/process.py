"""The common ``main`` of every process: launch.toml -> Node -> setup -> spin -> close."""

from __future__ import annotations

import argparse
import gc
import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

from swingstrike.runtime.config import LaunchError, load_launch
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import ParamSpec, declared_params, parse_assignment

Setup = Callable[[Node, dict[str, Any]], Any]

#: Set by the supervisor at a run's start: ``"STATUS_FD,GO_FD"``, the two pipe ends of the
#: process's start gate (see :func:`pass_start_gate`).
START_GATE_ENV = "SWINGSTRIKE_START_GATE"


def pass_start_gate(refusal: str | None) -> bool:
    """The start gate of a run: report this process's params check to the supervisor, then
    wait for its word. True: go on (open the bus, set up); False: end now, unstarted.

    At a run's start the supervisor starts every process at once, each behind a gate: it
    imports its module (the slow part, seconds of CPU each, so in parallel) and checks its
    params, then writes ``ok`` or ``refused <one-line reason>`` to its status pipe and
    blocks on its go pipe. Only when every process has reported ``ok`` does the supervisor
    write ``go`` to each, in launch order; otherwise it closes them and refuses the run
    with the first reason, and no process has opened the bus. A process started without
    the gate (a restart, or by hand) goes straight on.
    """
    spec = os.environ.pop(START_GATE_ENV, None)    # not inherited by anything it starts
    if spec is None:
        return refusal is None
    status_fd, go_fd = (int(fd) for fd in spec.split(","))
    # Until the word comes, a stop is the supervisor's to decide: it closes the go pipe
    # (and stops a process that then lingers with SIGTERM). A SIGINT here, while this
    # process may already be ending, would only print a traceback.
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with os.fdopen(status_fd, "w") as status:
            status.write(("ok" if refusal is None else f"refused {refusal}") + "\n")
        with os.fdopen(go_fd, "r") as go:
            word = go.readline().strip()
    except OSError:                     # the supervisor gave up the start
        return False
    if refusal is not None or word != "go":
        return False                    # ending unstarted: SIGINT stays ignored
    signal.signal(signal.SIGINT, previous)
    return True


def refuse_start(reason: str) -> int:
    """A process that cannot start (its params, its module): one line, exit status 2. At a
    run's start the line goes to the supervisor through the gate, which refuses the run."""
    if START_GATE_ENV in os.environ:
        pass_start_gate(reason)
    else:
        print(f"ERROR   {reason}", file=sys.stderr)
    return 2


def process_main(setup: Setup, argv: Sequence[str] | None = None, *,
                 evaluation: bool = False, params: ParamSpec | None = None) -> int:
    """Parse ``--launch FILE --name NAME [--run-dir DIR --run-id ID]``, build the node, run setup.

    The process's params (launch.toml's, then each ``--param KEY=VALUE``) are checked
    against ``params``, by default the declaration of the module that defines ``setup``
    (swingstrike.runtime.params), before the node is built: an invalid one is a one-line
    error and exit status 2. ``setup(node, params)`` gets them checked and completed (every
    declared key, of its type), wires the process (subscriptions, timers) and may return an
    object with a ``close()`` that is called before the session closes. A process that
    declares a ``stand`` param and sets none gets the run's stand description: ``--stand``,
    else the launch file's ``[stand] file`` (else its own default, the packaged stand).
    Exit status: 0 on
    a clean stop, 2 on a configuration error, 1 when setup fails.
    """
    parser = argparse.ArgumentParser()
    parser.add_argument("--launch", required=True, help="launch.toml")
    parser.add_argument("--name", required=True, help="this process's [process.NAME]")
    parser.add_argument("--run-dir", default=".", help="where this run's files go")
    parser.add_argument("--run-id", default="run", help="this run's name (log file stem)")
    parser.add_argument("--param", action="append", default=[], metavar="KEY=JSON",
                        help="override one of the process's params (value as JSON)")
    parser.add_argument("--stand", default=None, metavar="FILE",
                        help="the run's stand description (overrides the launch file's)")
    args = parser.parse_args(argv)
    try:
        launch = load_launch(args.launch)
        settings = launch.process(args.name)
    except LaunchError as exc:
        return refuse_start(str(exc))
    values = dict(settings.params)
    try:
        for item in args.param:
            try:
                key, value = parse_assignment(item)
            except LaunchError as exc:
                raise LaunchError(f"--param {exc}") from None
            values[key] = value
        if params is None:
            module = sys.modules.get(getattr(setup, "__module__", ""))
            if module is None:
                raise LaunchError(f"{args.name}: cannot tell which module declares its params")
            params = declared_params(module)
        stand = args.stand or launch.stand
        if stand is not None and "stand" in params.params and values.get("stand") is None:
            values["stand"] = str(stand)       # the run's stand, unless this process has its own
        checked = params.check(values, process=settings.name)
    except LaunchError as exc:
        return refuse_start(str(exc))
    if not pass_start_gate(None):
        return 0
    node = Node(settings, launch.bus, run_dir=args.run_dir, run_id=args.run_id,
                evaluation=evaluation, alive=False)
    node.launch = launch  # type: ignore[attr-defined]
    worker = None
    try:
        try:
            worker = setup(node, checked)
        except (LaunchError, ValueError, FileNotFoundError) as exc:
            node.log("error", f"cannot start: {exc}")
            return 2
        node.declare_alive()   # ready: its subscriptions are in place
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
