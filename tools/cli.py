"""The ``swingstrike`` command: run, bench, replay, log, calibrate, schemas."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from swingstrike import __version__
from swingstrike.resources import default_launch

DEFAULT_LAUNCH = default_launch()
DEFAULT_TRIALS = 10        # --op without --trials
DEFAULT_SEED = 1           # --op without --seed


def _xy_m(value: str) -> tuple[float, float]:
    """``X,Y`` in metres (``--rest1 0.0,-0.25``)."""
    parts = value.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        x, y = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres (e.g. 0.0,-0.25), got "
                                         f"{value!r}") from None
    if not all(map(math.isfinite, (x, y))):
        raise argparse.ArgumentTypeError(f"X,Y must be finite numbers, got {value!r}")
    return x, y


def _cmd_run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.text import Text

    from swingstrike.runtime.config import LaunchError, load_launch
    from swingstrike.supervisor import Supervisor

    console = Console()
    if not console.is_terminal:
        console = Console(width=160)

    def refuse(text: str) -> int:
        """One line "error: TEXT" (never wrapped, TEXT not read as markup), exit status 2."""
        console.print(Text("error: ", style="bold red") + Text(text), soft_wrap=True,
                      highlight=False)
        return 2

    try:
        launch = load_launch(args.launch)
    except LaunchError as exc:
        return refuse(str(exc))
    if args.duration is not None and args.duration <= 0:
        return refuse("--duration must be positive")
    log_dir = Path(args.log_dir or launch.supervisor.log_dir)
    run_id = time.strftime("run-%Y%m%d-%H%M%S")
    extra: dict[str, list[str]] = {}
    stand = args.stand.resolve() if args.stand else launch.stand
    if stand is not None:       # read it now: a bad stand is refused before anything starts
        from swingstrike.sim.config import StandConfigError, load_stand_config

        try:
            load_stand_config(stand)
        except StandConfigError as exc:
            return refuse(str(exc))
        if args.stand:
            for p in launch.processes:
                extra.setdefault(p.name, []).extend(["--stand", str(stand)])
    enable: tuple[str, ...] = ()
    if args.op is None:
        given = [flag for flag, value in (("--trials", args.trials), ("--seed", args.seed),
                                          ("--summary", args.summary)) if value is not None]
        if given:
            return refuse(f"{' and '.join(given)} only {'go' if len(given) > 1 else 'goes'} "
                          "with --op target|ball|combo (the trials of an operation)")
    else:
        names = [p.name for p in launch.processes]
        if "experiment" not in names:
            return refuse(f"{launch.path} has no [process.experiment]; --op needs one")
        trials = DEFAULT_TRIALS if args.trials is None else args.trials
        if trials < 1:
            return refuse("--trials must be at least 1")
        params = {"operation": args.op, "trials": trials,
                  "seed": DEFAULT_SEED if args.seed is None else args.seed}
        if args.summary is not None:
            params["summary"] = str(args.summary.resolve())
        extra["experiment"] = [a for k, v in params.items()
                               for a in ("--param", f"{k}={json.dumps(v)}")]
        extra["sim_stand"] = ["--param", f"operation={json.dumps(args.op)}"]
        enable = ("experiment",)
    for item in args.set or []:
        name, dot, rest = item.partition(".")
        if not dot or "=" not in rest or name not in {p.name for p in launch.processes}:
            return refuse(f"--set {item!r}: expected PROC.KEY=VALUE with PROC one of "
                          f"{', '.join(p.name for p in launch.processes)}")
        extra.setdefault(name, []).extend(["--param", rest])
    if args.only:
        unknown = sorted(set(args.only) - {p.name for p in launch.processes})
        if unknown:
            return refuse(f"--only: no process {', '.join(unknown)} in {launch.path} "
                          f"(have: {', '.join(p.name for p in launch.processes)})")
    sup = Supervisor(launch, log_dir=log_dir, run_id=run_id, duration_s=args.duration,
                     console=console, live=False if args.no_live else None, extra_args=extra,
                     enable=enable, only=tuple(args.only or ()))
    try:
        status = sup.run()   # checks every process's params before it starts any
    except (LaunchError, RuntimeError) as exc:   # LaunchError: a bad param (ParamsError)
        return refuse(str(exc))
    except KeyboardInterrupt:    # Ctrl-C while the params were checked: nothing started
        console.print("interrupted")
        return 130
    mcap = log_dir / f"{run_id}.mcap"
    if mcap.exists():
        console.print(f"log: {mcap} ({mcap.stat().st_size / 1e6:.1f} MB)")
    console.print(f"exit status {status}")
    return status


def _cmd_schemas(args: argparse.Namespace) -> int:
    from swingstrike.tools import gen_schemas

    return gen_schemas.main(["--check"] if args.check else [])


def _cmd_bench(args: argparse.Namespace) -> int:
    from rich.console import Console

    from swingstrike.tools.bench import run_bench

    console = Console() if Console().is_terminal else Console(width=120)
    only = [s.strip() for s in args.only.split(",")] if args.only else None
    return run_bench(only, args.quick, args.json, console)


def _cmd_log_info(args: argparse.Namespace) -> int:
    import os

    from swingstrike.logs.segments import LogError
    from swingstrike.tools.logs import cmd_info, consoles, report_error

    console, err = consoles()
    try:
        return cmd_info(args.log, args.json, console)   # every segment of the log
    except LogError as exc:
        return report_error(err, exc)
    except BrokenPipeError:  # `log info --json | head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def _cmd_log_recover(args: argparse.Namespace) -> int:
    from swingstrike.logs.segments import LogError
    from swingstrike.tools.logs import cmd_recover, consoles, report_error

    console, err = consoles()
    try:
        return cmd_recover(args.log, args.output, args.force, console)
    except LogError as exc:
        return report_error(err, exc)


def _cmd_log_render(args: argparse.Namespace) -> int:
    from swingstrike.logs.segments import LogError, resolve_log
    from swingstrike.tools.logs import consoles, report_error
    from swingstrike.tools.render_log import cmd_render

    console, err = consoles()
    try:
        # the log's first file (a run directory resolves to it); its segments are read too
        return cmd_render(resolve_log(args.log), args.topic, args.index, args.output, args.annotations,
                          args.scale, args.max_dt, console, err)
    except LogError as exc:
        return report_error(err, exc)


def _cmd_replay(args: argparse.Namespace) -> int:
    from swingstrike.logs.segments import LogError, find_segments
    from swingstrike.tools.logs import consoles, report_error
    from swingstrike.tools.replay import ReplayOptions, run_replay
    from swingstrike.tools.replay_bus import ReplayError
    from swingstrike.tools.replay_source import Selection

    console, err = consoles()
    if args.replace:
        # --replace re-runs the processes on the whole log and compares every output
        ignored = [flag for flag, given in (("--start", args.start != 0.0),
                                            ("--duration", args.duration is not None),
                                            ("--loop", args.loop)) if given]
        if ignored:
            return report_error(err, ValueError(
                f"{' and '.join(ignored)} cannot go with --replace: it replays the whole log "
                "into fresh processes and compares every output"))
    try:
        segments = find_segments(args.log)   # LOG: a log's first file or its run directory
    except LogError as exc:
        return report_error(err, exc)
    log = segments[0]
    if args.replace:
        from swingstrike.tools.replace import run_replace
        if len(segments) > 1:
            # the comparison reads the recorded outputs from one file
            return report_error(err, LogError(
                f"{log}: --replace needs a log of one file; this one has {len(segments)} "
                f"segments ({', '.join(p.name for p in segments)}): the recorder was "
                "restarted during the run"))
        try:
            return run_replace(log, args.replace, args.launch or DEFAULT_LAUNCH,
                               args.rate if args.rate > 0 else 1.0, args.tolerance, console)
        except (LogError, ReplayError) as exc:
            return report_error(err, exc)
    opts = ReplayOptions(
        log=log, launch=args.launch, hub=args.hub, hub_listen=args.hub_listen,
        rate=args.rate, loop=args.loop, strict=args.strict, quiet=args.quiet, wait_s=args.wait,
        shm=args.shm,
        selection=Selection(topics=tuple(args.topics), exclude=tuple(args.exclude),
                            include_system=args.include_system,
                            include_derived=args.include_derived, start_s=args.start,
                            duration_s=args.duration))
    try:
        return run_replay(opts, console, err)
    except (LogError, ReplayError) as exc:
        return report_error(err, exc)
    except KeyboardInterrupt:
        err.print("interrupted")
        return 130


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from rich.console import Console

    from swingstrike.resources import user_calibration
    from swingstrike.tools.calibrate import run_calibrate

    if args.log is None and not args.live:
        print("error: give a LOG.mcap or --live", file=sys.stderr)
        return 2
    hub = None
    if args.live:
        from swingstrike.runtime.config import LaunchError, load_launch
        try:
            hub = load_launch(args.launch).bus.hub
        except LaunchError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    return run_calibrate(args.log, args.output or user_calibration(), live_hub=hub,
                         duration_s=args.duration, start_s=args.start, tape_m=args.tape,
                         stand=args.stand, console=Console(), rest1_m=args.rest1)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="swingstrike", description=__doc__)
    parser.add_argument("--version", action="version", version=f"swingstrike {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="start the stand from a launch file (supervisor)")
    run.add_argument("--launch", type=Path, default=DEFAULT_LAUNCH,
                     help=f"launch file (default: the default stand, {DEFAULT_LAUNCH})")
    run.add_argument("--duration", type=float, default=None,
                     help="stop after the stand has run this many seconds, counted from when "
                     "every process is up (default: until Ctrl-C)")
    run.add_argument("--log-dir", type=Path, default=None,
                     help="where the run's MCAP goes (default: [supervisor] log_dir)")
    run.add_argument("--op", choices=("target", "ball", "combo"), default=None,
                     help="run trials of this operation on the simulated stand")
    run.add_argument("--trials", type=int, default=None,
                     help=f"with --op: how many trials (default {DEFAULT_TRIALS})")
    run.add_argument("--seed", type=int, default=None,
                     help=f"with --op: seed of the first trial (default {DEFAULT_SEED})")
    run.add_argument("--summary", type=Path, default=None,
                     help="with --op: write the JSON summary here")
    run.add_argument("--stand", type=Path, default=None, metavar="FILE",
                     help="the stand description every process reads (default: the launch "
                     "file's [stand] file, else the packaged stand.toml)")
    run.add_argument("--set", action="append", default=None, metavar="PROC.KEY=VALUE",
                     help="override one param of one process (VALUE as JSON, else a plain "
                     "string), e.g. --set sim_stand.operation=calibration; checked against "
                     "the process's declared params (docs/params.md) before any process "
                     "opens the bus")
    run.add_argument("--only", nargs="+", default=None, metavar="PROC",
                     help="start only these processes of the launch file")
    run.add_argument("--no-live", action="store_true",
                     help="print the status table periodically instead of a live display")
    run.set_defaults(func=_cmd_run)

    bench = sub.add_parser("bench", help="measure every speed and accuracy figure in one run")
    bench.add_argument("--json", type=Path, default=Path("bench.json"),
                       help="write the figures here (default bench.json)")
    bench.add_argument("--only", default=None, help="comma-separated stages (default: all)")
    bench.add_argument("--quick", action="store_true", help="fewer samples, for a smoke run")
    bench.set_defaults(func=_cmd_bench)

    cal = sub.add_parser("calibrate", help="stand calibration (section 7) from a log or live")
    cal.add_argument("log", type=Path, nargs="?", default=None, help="MCAP log of a free oscillation")
    cal.add_argument("--live", action="store_true", help="collect from the running stand instead")
    cal.add_argument("--launch", type=Path, default=DEFAULT_LAUNCH, help="(with --live) its launch file")
    cal.add_argument("--duration", type=float, default=30.0, help="seconds of oscillation to use")
    cal.add_argument("--start", type=float, default=2.0, help="skip this many seconds of the log")
    cal.add_argument("--tape", type=float, default=0.50,
                     help="tape-measured distance between the rest positions, m")
    cal.add_argument("--rest1", type=_xy_m, default=None,
                     metavar="X,Y", help="ball 1's rest position measured in the stand frame, m "
                     "(default: the stand file's)")
    cal.add_argument("--stand", type=Path, default=None, help="stand TOML (string length, camera height)")
    cal.add_argument("-o", "--output", type=Path, default=None,
                     help="calibration file to write (default: the per-user one, "
                     "$XDG_DATA_HOME/swingstrike/calibration.toml, which the tracker and "
                     "estimator then read)")
    cal.set_defaults(func=_cmd_calibrate)

    sch = sub.add_parser("schemas", help="regenerate (or --check) the protobuf code")
    sch.add_argument("--check", action="store_true")
    sch.set_defaults(func=_cmd_schemas)

    log = sub.add_parser("log", help="inspect, recover and render recorded MCAP logs")
    log_sub = log.add_subparsers(dest="log_command", required=True)
    info = log_sub.add_parser("info", help="topics, counts, rates, dropped frames, CRC check")
    info.add_argument("log", type=Path,
                      help="a log: its first file RUN.mcap (its segments RUN.N.mcap are read "
                           "too) or the run's directory; a killed recorder's too")
    info.add_argument("--json", action="store_true", help="print JSON instead of tables")
    info.set_defaults(func=_cmd_log_info)
    rec = log_sub.add_parser("recover", help="rewrite a killed recorder's log as a valid MCAP")
    rec.add_argument("log", type=Path,
                     help="the broken MCAP file (left untouched); one segment file at a time")
    rec.add_argument("-o", "--output", type=Path, default=None,
                     help="where to write (default: LOG.recovered.mcap beside it)")
    rec.add_argument("--force", action="store_true", help="overwrite an existing output")
    rec.set_defaults(func=_cmd_log_recover)
    ren = log_sub.add_parser("render", help="one frame with its annotations drawn, as a PNG")
    ren.add_argument("log", type=Path, help="a log: RUN.mcap (with its segments) or its directory")
    ren.add_argument("--topic", default="ss/camera/cam0/frames", help="a swingstrike.Frame topic")
    ren.add_argument("--index", type=int, default=0,
                     help="which frame, in log-time order (negative: from the end)")
    ren.add_argument("-o", "--output", type=Path, default=None,
                     help="the PNG (default: LOGSTEM-frameN.png here)")
    ren.add_argument("--annotations", default=None,
                     help="foxglove.ImageAnnotations topic (default: the camera's annotations)")
    ren.add_argument("--scale", type=int, default=2, help="pixel magnification (default 2)")
    ren.add_argument("--max-dt", type=float, default=0.1,
                     help="ignore annotations further than this from the frame, s (default 0.1)")
    ren.set_defaults(func=_cmd_log_render)

    rep = sub.add_parser("replay", help="republish a recorded log over zenoh, paced on log time")
    rep.add_argument("log", type=Path,
                     help="a log: RUN.mcap (its segments RUN.N.mcap are replayed too, in "
                          "log-time order) or the run's directory")
    rep.add_argument("--launch", type=Path, default=DEFAULT_LAUNCH,
                     help=f"launch file whose [bus] hub to join (default: {DEFAULT_LAUNCH.name})")
    rep.add_argument("--hub", default=None, help="hub endpoint, overriding the launch file's")
    rep.add_argument("--hub-listen", action="store_true",
                     help="no stand running: listen on the hub endpoint ourselves")
    rep.add_argument("--rate", type=float, default=1.0,
                     help="speed: 1 = real time (default), 2 = twice as fast, 0 = flat out")
    rep.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    rep.add_argument("--start", type=float, default=0.0,
                     help="begin this many seconds after the log's first message")
    rep.add_argument("--duration", type=float, default=None, help="replay only this many seconds")
    rep.add_argument("--replace", nargs="+", default=None, metavar="PROC",
                     help="re-run these processes (tracker, estimator, planner) on the recorded "
                     "inputs and compare their outputs with the recorded ones")
    rep.add_argument("--tolerance", type=float, default=1e-9,
                     help="with --replace: relative tolerance for float fields")
    rep.add_argument("--topics", nargs="+", default=[], metavar="PATTERN",
                     help="only these topics (globs; * within a level, ** across levels). "
                          "The arm's and experiment's topics (ss/arm/setpoint, ss/arm/state, "
                          "ss/planner/plan, ss/experiment/command) are held back unless named "
                          "exactly here, and refused while an arm driver is alive")
    rep.add_argument("--exclude", nargs="+", default=[], metavar="PATTERN",
                     help="not these topics")
    rep.add_argument("--include-system", action="store_true",
                     help="also replay ss/heartbeat/*, ss/log/* (left out by default)")
    rep.add_argument("--include-derived", action="store_true",
                     help="also replay the recorder's Foxglove images ss/camera/*/image "
                          "(never on the bus; left out by default)")
    rep.add_argument("--strict", action="store_true",
                     help="refuse a truncated or damaged log instead of replaying its readable part")
    rep.add_argument("--wait", type=float, default=2.0,
                     help="wait up to this long for subscribers before starting, s (default 2)")
    rep.add_argument("--shm", action="store_true",
                     help="send frames through shared memory, as the grabber does (the replay "
                          "then lingers 1 s before exiting so receivers can read the last ones)")
    rep.add_argument("--quiet", action="store_true", help="no progress display")
    rep.set_defaults(func=_cmd_replay)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
