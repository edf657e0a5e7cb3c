"""Supervisor: starts every process of launch.toml, watches, restarts by policy, stops cleanly.

Each child runs ``python -m MODULE --launch FILE --name NAME --run-dir DIR --run-id ID`` in
its own process group (Ctrl-C reaches only the supervisor, which forwards it), with its
output prefixed by its name. At the run's start every child is started at once behind a
start gate: it imports its module and checks its params (launch.toml's plus the command
line's overrides) against its module's declaration (swingstrike.runtime.params), reports,
and waits; only when all are checked are they let go, in launch order, so a bad param
refuses the whole run before any process opens the bus. The supervisor's zenoh
session is the hub the children connect to; it reads their heartbeats for the live status
table. Stopping is SIGINT, then SIGTERM, then SIGKILL, each after the process's
``stop_timeout_s``.

Restarts are a rate, as systemd's StartLimitBurst / StartLimitIntervalSec count them: a
process that ends and whose policy restarts it is restarted (after its backoff) if fewer
than ``max_restarts`` restarts of it were decided within the last ``restart_window_s``;
otherwise it has failed for good (swingstrike.runtime.restart). A crash now and then over a
long run is therefore always restarted; a process that keeps crashing is not. Each process's
record and the status table are swingstrike.runtime.supervised's.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import zenoh
from rich.console import Console
from rich.live import Live
from rich.table import Table
from rich.text import Text

from swingstrike.msgs import Heartbeat
from swingstrike.runtime import topics
from swingstrike.runtime.bus import MalformedMessage, decode, open_session
from swingstrike.runtime.config import LaunchConfig, ProcessConfig
from swingstrike.runtime.params import ParamsError
from swingstrike.runtime.process import START_GATE_ENV
from swingstrike.runtime.restart import next_backoff_s, wants_restart
from swingstrike.runtime.supervised import COLOURS, ENDED, Child, status_table

#: How long the start gate waits for every process to import its module and check its
#: params (s): minutes on a loaded machine, with cold caches.
GATE_TIMEOUT_S = 300.0
# --duration counts from when every process is up, or at the latest this long after the
# start gates (s): a process that never comes up does not make a timed run endless
UP_WAIT_S = 60.0
# After a stop behind the start gates, how long the processes may take to reach their
# closed gates and end there on their own (s), before they are stopped as ever
UNSTARTED_GRACE_S = 15.0
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


class _StartStopped(Exception):
    """A stop signal came while the processes were behind their start gates."""


class Supervisor:
    """Runs one launch file (see module docstring); ``run()`` returns the exit status."""

    def __init__(self, launch: LaunchConfig, *, log_dir: Path, run_id: str,
                 duration_s: float | None = None, console: Console | None = None,
                 live: bool | None = None, extra_args: dict[str, list[str]] | None = None,
                 enable: tuple[str, ...] = (), only: tuple[str, ...] = (),
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.launch = launch
        self.clock = clock             # s; the restart decisions and backoffs run on it
        self.log_dir = log_dir
        self.run_id = run_id
        self.duration_s = duration_s
        self.console = console or Console()
        self.live = self.console.is_terminal if live is None else live
        self.extra_args = extra_args or {}
        self.print_interval_s = 10.0   # status table period when not on a terminal
        chosen = [q for q in launch.processes
                  if ((q.name in only) if only else (q.enabled or q.name in enable))]
        self.children = [Child(p, COLOURS[i % len(COLOURS)]) for i, p in enumerate(chosen)]
        self._by_name = {c.cfg.name: c for c in self.children}
        self._stop_reason: str | None = None
        self._failed_required: str | None = None
        self._print_lock = threading.RLock()
        self._signal: str | None = None
        self._session: zenoh.Session | None = None
        self._subs: list = []
        self._live: Live | None = None

    # -- output ----------------------------------------------------------------------------
    def say(self, text: str, style: str = "bold") -> None:
        with self._print_lock:
            self.console.print(Text(f"[supervisor] {text}", style=style), soft_wrap=True,
                               highlight=False)

    def _pump(self, child: Child, stream) -> None:
        prefix = Text(f"[{child.cfg.name}] ", style=child.colour)
        for raw in iter(stream.readline, b""):
            line = raw.decode("utf-8", "replace").rstrip("\n")
            child.lines.append(line)
            with self._print_lock:
                self.console.print(prefix + Text(line), soft_wrap=True, highlight=False)
        stream.close()

    # -- bus ---------------------------------------------------------------------------------
    def _open_bus(self) -> None:
        try:
            self._session = open_session(self.launch.bus, hub=True)
        except zenoh.ZError as exc:
            raise RuntimeError(f"cannot listen on {self.launch.bus.hub} ({exc}); is another "
                               "swingstrike run using it? Stop it or set [bus] hub in the "
                               "launch file") from None

        def on_heartbeat(sample: zenoh.Sample) -> None:
            try:
                hb = decode(sample, Heartbeat)
            except MalformedMessage:
                return
            child = self._by_name.get(hb.process)
            if child is not None and child.pid == hb.pid:
                child.heartbeat, child.heartbeat_at = hb, self.clock()

        def on_alive(sample: zenoh.Sample) -> None:
            name = str(sample.key_expr).rsplit("/", 1)[-1]
            child = self._by_name.get(name)
            if child is not None:
                child.ready = sample.kind == zenoh.SampleKind.PUT

        self._subs.append(self._session.declare_subscriber(
            topics.HEARTBEAT.format(process="*"), on_heartbeat))
        self._subs.append(self._session.liveliness().declare_subscriber(
            topics.ALIVE.format(process="*"), on_alive, history=True))

    # -- process control -------------------------------------------------------------------
    def _process_args(self, cfg: ProcessConfig) -> list[str]:
        """The arguments after the launcher's own: launch.toml's ``args``, then ours."""
        return [*cfg.args, *self.extra_args.get(cfg.name, [])]

    def _command(self, cfg: ProcessConfig) -> list[str]:
        return [sys.executable, "-m", "swingstrike.runtime.launcher", cfg.module,
                "--launch", str(self.launch.path),
                "--name", cfg.name, "--run-dir", str(self.log_dir), "--run-id", self.run_id,
                *self._process_args(cfg)]

    def _start_gated(self) -> None:
        """Start every child behind its start gate, wait until each has checked its params,
        then let them go in launch order (a ``wait_ready`` one is let go and waited for
        before the next); see :func:`swingstrike.runtime.process.pass_start_gate`.

        The children import their modules (seconds of CPU each) at once, so the run starts
        in about the time of the slowest rather than of all of them in turn, and none opens
        the bus before all are checked. Raises ParamsError (one line: process, key, what is
        allowed) if any refuses, or one ends or says nothing within ``GATE_TIMEOUT_S``; the
        children, still behind their gates, are then stopped.
        """
        gates: dict[str, tuple[int, int]] = {}
        t0 = time.monotonic()
        try:
            for child in self.children:
                status_r, status_w = os.pipe()
                go_r, go_w = os.pipe()
                try:
                    self._start(child, gate=(status_w, go_r))
                finally:
                    os.close(status_w)
                    os.close(go_r)
                gates[child.cfg.name] = (status_r, go_w)
            words = self._read_gates({n: g[0] for n, g in gates.items()})
            refused = next((words[c.cfg.name] for c in self.children
                            if words[c.cfg.name] != "ok"), None)
            if refused is not None:
                raise ParamsError(refused.removeprefix("refused "))
            self.say(f"params of {len(self.children)} processes checked in "
                     f"{time.monotonic() - t0:.1f} s (imports included)", "dim")
            self.log_dir.mkdir(parents=True, exist_ok=True)
            for child in self.children:
                _, go_w = gates.pop(child.cfg.name)
                try:
                    os.write(go_w, b"go\n")
                except OSError:
                    pass                # it ended meanwhile: the main loop sees the exit
                finally:
                    os.close(go_w)
                child.started_at = self.clock()
                child.released = True
                self._say_started(child)
                if child.cfg.wait_ready:
                    self._wait_ready(child)
                if self._signal is not None:
                    break
        finally:
            for status_r, go_w in gates.values():   # not let go: they end unstarted
                for fd in (status_r, go_w):
                    try:
                        os.close(fd)
                    except OSError:
                        pass

    def _read_gates(self, status_fds: dict[str, int]) -> dict[str, str]:
        """Each child's one word from its start gate: ``ok``, ``refused REASON``, or why
        it said nothing (it ended first, or the timeout passed, or the run was stopped)."""
        import selectors

        words: dict[str, str] = {}
        buffers = {name: b"" for name in status_fds}
        with selectors.DefaultSelector() as sel:
            for name, fd in status_fds.items():
                sel.register(fd, selectors.EVENT_READ, name)
            deadline = time.monotonic() + GATE_TIMEOUT_S
            while len(words) < len(status_fds):
                if self._signal is not None:
                    raise _StartStopped(self._signal)
                if time.monotonic() > deadline:
                    slow = ", ".join(n for n in status_fds if n not in words)
                    raise ParamsError(f"{slow}: no params check within {GATE_TIMEOUT_S:g} s")
                for key, _ in sel.select(timeout=0.1):
                    name = key.data
                    chunk = os.read(key.fd, 4096)
                    buffers[name] += chunk
                    if chunk and b"\n" not in buffers[name]:
                        continue
                    sel.unregister(key.fd)
                    line = buffers[name].split(b"\n", 1)[0].decode("utf-8", "replace")
                    words[name] = line or self._ended_before_gate(self._by_name[name])
        return words

    def _ended_before_gate(self, child: Child) -> str:
        """Why a child closed its status pipe without a word (its module failed to import)."""
        try:
            code = child.popen.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            code = None
        time.sleep(0.05)             # its last lines reach the pump
        last = next((ln for ln in reversed(child.lines) if ln.strip()), "no output")
        return (f"refused {child.cfg.name}: it ended (status {code}) before checking its "
                f"params: {last}")

    def _wait_ready(self, child: Child) -> None:
        deadline = time.monotonic() + child.cfg.ready_timeout_s
        while (not child.ready and child.alive and time.monotonic() < deadline
               and self._signal is None):
            time.sleep(0.02)
        if not child.ready:
            self.say(f"{child.cfg.name} not ready after {child.cfg.ready_timeout_s:.0f} s; "
                     "going on", "yellow")

    def _start(self, child: Child, gate: tuple[int, int] | None = None) -> None:
        """Start ``child``; with ``gate`` (its status pipe's write end, its go pipe's read
        end) it stops at its start gate (see :meth:`_start_gated`)."""
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        env.pop(START_GATE_ENV, None)
        if gate is not None:
            env[START_GATE_ENV] = f"{gate[0]},{gate[1]}"
        child.ready = False
        child.heartbeat = None
        child.released = child.released or gate is None    # a restart has no gate
        child.popen = subprocess.Popen(self._command(child.cfg), stdout=subprocess.PIPE,
                                       stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                       env=env, start_new_session=True,
                                       pass_fds=gate or (), preexec_fn=_die_with_parent)
        child.state = "running"
        child.started_at = self.clock()
        child.exit_code = None
        child._cpu_prev = None
        threading.Thread(target=self._pump, args=(child, child.popen.stdout), daemon=True,
                         name=f"pump-{child.cfg.name}").start()
        if gate is None:            # a gated one is "started" when let go
            self._say_started(child)

    def _say_started(self, child: Child) -> None:
        self.say(f"started {child.cfg.name} (pid {child.pid})"
                 + (f", restart {child.restarts}" if child.restarts else ""), "dim")

    def _on_exit(self, child: Child, code: int) -> None:
        child.exit_code = code
        cfg = child.cfg
        what = f"exited with status {code}" if code >= 0 else f"killed by {signal.Signals(-code).name}"
        if self._stop_reason is not None:
            child.state = "stopped"
            return
        failed = code != 0
        restart = wants_restart(cfg.restart, failed)
        now = self.clock()
        if restart and child.budget.take(now):
            child.backoff_s = next_backoff_s(child.backoff_s, now - child.started_at,
                                             stable_after_s=self.launch.supervisor.stable_after_s,
                                             first_s=cfg.backoff_s, max_s=cfg.backoff_max_s)
            child.state = "backoff"
            child.next_start_at = now + child.backoff_s
            self.say(f"{cfg.name} {what}; restarting in {child.backoff_s:.2f} s "
                     f"(restart {child.budget.in_window(now)} of at most {cfg.max_restarts} "
                     f"within {cfg.restart_window_s:g} s)", "yellow")
            return
        if not failed:
            child.state = "exited"
            self.say(f"{cfg.name} {what}", "dim")
            if cfg.ends_run:
                self._request_stop(f"{cfg.name} finished")
            elif cfg.required and cfg.restart != "never":
                self._request_stop(f"required process {cfg.name} exited")
            return
        child.state = "failed"
        reason = (f"{cfg.name} {what}"
                  + (f" after {child.restarts} restarts" if child.restarts else "")
                  + (f" ({cfg.max_restarts} restarts within {cfg.restart_window_s:g} s is "
                     "its limit)" if restart else ""))
        self.say(reason, "bold red")
        if cfg.required:
            self._failed_required = reason
            self._request_stop(f"required process failed: {reason}")

    def _request_stop(self, reason: str) -> None:
        if self._stop_reason is None:
            self._stop_reason = reason
            self.say(f"stopping: {reason}")

    def _end_unstarted(self) -> None:
        """After a stop behind the start gates (closed by now): each process ends at its
        gate once it has imported; wait for that up to UNSTARTED_GRACE_S, then stop the
        rest as ever. A process that never passed its gate did not run: how it ended is not
        a failure of the run."""
        deadline = time.monotonic() + UNSTARTED_GRACE_S
        while any(c.alive for c in self.children) and time.monotonic() < deadline:
            time.sleep(0.02)
        self._stop_all()
        for c in self.children:
            if not c.released:
                c.state, c.exit_code = "stopped", None

    def _stop_all(self) -> None:
        """SIGINT, then SIGTERM, then SIGKILL, each after the process's stop timeout."""
        for c in self.children:
            if c.state == "backoff":
                c.state = "stopped"
        # Processes others wait for (the recorder) stop last, so they see the others stop.
        self._stop_group([c for c in self.children if c.alive and not c.cfg.wait_ready])
        self._stop_group([c for c in self.children if c.alive])
        for c in self.children:
            if c.popen is not None:
                code = c.popen.wait()
                if c.state in ("stopping", "running"):
                    c.exit_code = code
                    c.state = "killed" if c.killed else "stopped"

    def _stop_group(self, pending: list[Child]) -> None:
        steps = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)
        for sig in steps:
            if not pending:
                break
            for c in pending:
                c.state = "stopping"
                if sig == signal.SIGKILL:
                    c.killed = True
                    self.say(f"{c.cfg.name} did not stop; sending SIGKILL", "bold red")
                try:
                    os.kill(c.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = {c.cfg.name: time.monotonic() + c.cfg.stop_timeout_s for c in pending}
            while pending:
                pending = [c for c in pending if c.popen.poll() is None]
                if not pending or all(time.monotonic() > deadline[c.cfg.name] for c in pending):
                    break
                time.sleep(0.02)

    # -- status ------------------------------------------------------------------------------
    def table(self) -> Table:
        """The status table: one row per process."""
        return status_table(self.children, f"swingstrike {self.run_id}", self.clock(),
                            self.launch.supervisor.heartbeat_timeout_s)

    # -- main loop --------------------------------------------------------------------------
    def run(self) -> int:
        """Start everything, supervise until stopped, return 0 only for a clean run.

        Raises ParamsError, with every process stopped before it opened the bus, if one
        refuses its params at the start gate."""
        self._open_bus()
        # The handler only records the signal: it runs in the main thread, possibly while
        # that thread holds the print lock, so it must not print (or take any lock).
        previous = {s: signal.signal(s, lambda signum, _f: setattr(
            self, "_signal", signal.Signals(signum).name)) for s in (signal.SIGINT, signal.SIGTERM)}
        last_status = 0.0
        last_print = self.clock()
        refused = False
        try:
            if self.live:
                self._live = Live(self.table(), console=self.console, refresh_per_second=2,
                                  transient=False, redirect_stdout=False)
                self._live.start()
            try:
                self._start_gated()
            except ParamsError:
                self._stop_reason = "a process refused to start"
                self._stop_all()
                refused = True
                raise
            except _StartStopped as stopped:   # Ctrl-C while they import: a plain stop
                self._request_stop(f"{stopped} received while the processes started")
                self._end_unstarted()
                return self.exit_status()
            # the duration is of the stand running: it counts from when every process is
            # up (on a first start after an install the compiled kernels are built first),
            # or at the latest UP_WAIT_S after the start gates
            t_gate, t0 = self.clock(), None
            while self._stop_reason is None or self._signal is not None:
                now = self.clock()
                if self._signal is not None:
                    self._request_stop(f"{self._signal} received")
                    break
                if t0 is None and (now - t_gate >= UP_WAIT_S or all(
                        c.ready or c.state in ENDED
                        for c in self.children)):
                    t0 = now
                if (self.duration_s is not None and t0 is not None
                        and now - t0 >= self.duration_s):
                    self._request_stop(f"duration {self.duration_s:g} s reached")
                    break
                for child in self.children:
                    if child.state == "running" and child.popen.poll() is not None:
                        self._on_exit(child, child.popen.returncode)
                    elif child.state == "backoff" and now >= child.next_start_at:
                        child.restarts += 1
                        self._start(child)
                if all(c.state in ENDED for c in self.children):
                    self._request_stop("every process has ended")
                if now - last_status >= self.launch.supervisor.status_interval_s:
                    for c in self.children:
                        c.update_cpu()
                    last_status = now
                    if self._live is not None:
                        self._live.update(self.table())
                if self._live is None and now - last_print >= self.print_interval_s:
                    last_print = now
                    with self._print_lock:
                        self.console.print(self.table())
                time.sleep(0.02)
            self._stop_all()
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
            if self._live is not None:
                if not refused:
                    self._live.update(self.table())
                self._live.stop()
            elif not refused:
                with self._print_lock:
                    self.console.print(self.table())
            for sub in self._subs:
                try:
                    sub.undeclare()
                except Exception:  # noqa: BLE001
                    pass
            if self._session is not None:
                self._session.close()
        return self.exit_status()

    def exit_status(self) -> int:
        """0 when every process stopped cleanly (exit 0) and none failed; 1 otherwise."""
        if self._failed_required is not None:
            return 1
        bad = [c for c in self.children
               if c.state in ("failed", "killed") or (c.exit_code not in (0, None))]
        for c in bad:
            self.say(f"not clean: {c.cfg.name} {c.state} (exit {c.exit_code})", "red")
        return 1 if bad else 0
