"""Starts one process module for the supervisor: ``python -m swingstrike.runtime.launcher MODULE ARGS``.

Importing a process (numpy, zenoh, pinocchio) takes a second or more; a stop request
(SIGINT/SIGTERM) that arrives meanwhile must end the process cleanly instead of raising
KeyboardInterrupt out of an import. So signals are first only recorded, the module is
imported, and if a stop came during the import the process exits 0 without starting.
"""

from __future__ import annotations

import importlib
import signal
import sys

_stopped: list[int] = []


def _record(signum: int, _frame: object) -> None:
    _stopped.append(signum)


def main() -> int:
    if len(sys.argv) < 2:
        print("usage: python -m swingstrike.runtime.launcher MODULE [ARGS...]", file=sys.stderr)
        return 2
    previous = {s: signal.signal(s, _record) for s in (signal.SIGINT, signal.SIGTERM)}
    module = importlib.import_module(sys.argv[1])
    if _stopped:
        return 0
    for s, h in previous.items():
        signal.signal(s, h)
    from swingstrike.runtime.params import ParamsError, declared_params
    from swingstrike.runtime.process import process_main, refuse_start

    setup = getattr(module, "setup", None)
    if setup is None:
        return refuse_start(f"{sys.argv[1]} has no setup(node, params)")
    try:
        params = declared_params(module)
    except ParamsError as exc:
        return refuse_start(str(exc))
    return process_main(setup, sys.argv[2:], params=params,
                        evaluation=bool(getattr(module, "EVALUATION", False)))


if __name__ == "__main__":
    sys.exit(main())
