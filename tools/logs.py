"""`swingstrike log info` / `log recover` on the terminal: the printing side of swingstrike.logs.

Reading, decoding, restoring and recovering logs is the library's (swingstrike.logs); this
module prints what it finds.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from rich.console import Console

from swingstrike.logs.info import log_info
from swingstrike.logs.recovery import RecoverReport, recover
from swingstrike.logs.segments import find_segments


def consoles() -> tuple[Console, Console]:
    """stdout and stderr consoles for the log commands (160 columns when not a terminal)."""
    out = Console()
    err = Console(stderr=True)
    return (out if out.is_terminal else Console(width=160),
            err if err.is_terminal else Console(stderr=True, width=160))


def report_error(err: Console, exc: Exception) -> int:
    """Print a user-facing error as one line; the exit status for it (2)."""
    err.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
    return 2


def _t(ns: int | None) -> str:
    return "-" if ns is None else f"{ns * 1e-9:.3f}"


def _size(n: int) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000  # type: ignore[assignment]
    return f"{n} B"


def _state(finalised: bool, summary: bool) -> str:
    return ("[green]finalised[/], summary present" if finalised and summary
            else "[green]finalised[/], [yellow]no summary[/]" if finalised
            else "[bold red]not finalised[/] (no footer: recorder killed or still writing)")


def _print_file(f: dict[str, Any], console: Console, indent: str) -> None:
    """Chunks and where reading stopped, for one file of a log (``f``: log_info or a segment)."""
    ch = f["chunks"]
    crc = (f"{ch['crc_checked']} CRC ok" + (f", {ch['without_crc']} without CRC"
                                            if ch["without_crc"] else ""))
    line = (f"{indent}chunks: {ch['total']} complete ({', '.join(ch['compression']) or '-'}), "
            f"{ch['ok']} readable, {crc}")
    console.print(line if not ch["bad"] else line + f", [bold red]{len(ch['bad'])} bad[/]")
    for bad in ch["bad"]:
        console.print(f"{indent}  [red]chunk at offset {bad['offset']}: {bad['status']}[/] "
                      f"(log time {_t(bad['start_ns'])}..{_t(bad['end_ns'])} s lost)")
    stop = f["stopped"]
    style = "green" if f["finalised"] else "bold red" if stop["invalid"] else "yellow"
    console.print(f"{indent}read up to byte {stop['offset']} of {f['size_bytes']}: "
                  f"[{style}]{stop['reason']}[/]")
    tail = stop["truncated_tail"]
    if tail and tail["start_ns"] is not None:
        console.print(f"{indent}  the cut chunk covered log time {_t(tail['start_ns'])}.."
                      f"{_t(tail['end_ns'])} s")


def print_info(info: dict[str, Any], console: Console) -> None:
    """The rich rendering of :func:`log_info`."""
    from rich.table import Table  # noqa: PLC0415

    segments = info["segments"]
    several = len(segments) > 1
    console.print(f"[bold]{info['path']}[/]  {_size(info['size_bytes'])}  "
                  + (f"{len(segments)} segments, " if several else "")
                  + _state(info["finalised"], info["summary"]))
    if info["library"]:
        console.print(f"  written by {info['library']}"
                      + (f", profile {info['profile']!r}" if info["profile"] else ""))
    names = ", ".join(Path(sg["path"]).name for sg in segments)
    console.print(f"  segments: {len(segments)} read ({names})"
                  + (f", [bold red]{len(info['unreadable_segments'])} unreadable[/]"
                     if info["unreadable_segments"] else ""))
    for why in info["unreadable_segments"]:
        console.print(f"    [red]not read: {why}[/]")
    if not several:
        for name, meta in info["metadata"].items():
            console.print(f"  metadata {name}: " + ", ".join(f"{k}={v}" for k, v in meta.items()))
        _print_file(info, console, "  ")
    for sg in segments if several else ():
        gap = sg["gap_before_s"]
        console.print(f"  segment {sg['position']}: [bold]{Path(sg['path']).name}[/]  "
                      f"{_size(sg['size_bytes'])}  {_state(sg['finalised'], sg['summary'])}"
                      + (f"  [yellow](log time {gap:.3f} s after the previous segment's "
                         "last message)[/]" if gap is not None else ""))
        for name, meta in sg["metadata"].items():
            console.print(f"    metadata {name}: " + ", ".join(f"{k}={v}" for k, v in meta.items()))
        _print_file(sg, console, "    ")
        console.print(f"    messages: {sg['messages']}  log time {_t(sg['start_ns'])} .. "
                      f"{_t(sg['end_ns'])} s")
    console.print(f"  messages: {info['messages']}  duration {info['duration_s']:.3f} s  "
                  f"log time {_t(info['start_ns'])} .. {_t(info['end_ns'])} s (monotonic)")
    if info["summary_statistics"] is not None:
        s = info["summary_statistics"]
        console.print(f"  summary statistics: {s['messages']} messages in {s['chunks']} chunks")
    if info["orphan_messages"]:
        console.print(f"  [red]{info['orphan_messages']} messages on channels never defined "
                      "(their chunk was lost)[/]")
    table = Table(pad_edge=False, box=None, show_edge=False)
    for col in ("topic", "schema", "messages", "rate Hz", "bytes", "first s", "last s"):
        table.add_column(col, justify="left" if col in ("topic", "schema") else "right")
    for t in info["topics"]:
        bad = f" [red]({t['undecodable']} undecodable)[/]" if t["undecodable"] else ""
        table.add_row(t["topic"], t["schema"] or "[red](none)[/]", f"{t['messages']}{bad}",
                      "-" if t["rate_hz"] is None else f"{t['rate_hz']:.1f}", _size(t["bytes"]),
                      _t(t["first_ns"]), _t(t["last_ns"]))
    console.print(table)
    for t in info["topics"]:
        if t["undecodable"]:
            console.print(f"  [red]{t['topic']}: {t['undecodable']} messages do not decode: "
                          f"{t['undecodable_reason']}[/]")
    for topic, fs in info["frames"].items():
        colour = "green" if not (fs["missing"] or fs["grabber_dropped"]) else "yellow"
        console.print(f"  [{colour}]{topic}: {fs['frames']} frames {fs['width']}x{fs['height']}, "
                      f"seq {fs['first_seq']}..{fs['last_seq']}, {fs['missing']} missing "
                      f"(seq gaps), {fs['grabber_dropped']} dropped by the grabber"
                      + (f", {fs['seq_resets']} grabber restarts" if fs["seq_resets"] else "")
                      + "[/]")
    console.print("  schemas: " + ", ".join(f"{s['name']} ({s['encoding']})"
                                            for s in info["schemas"]))
    for p in info["problems"]:
        console.print(f"  [yellow]warning: {p}[/]")
    if info["damaged"]:
        console.print("  [bold]this log is damaged or unfinished: "
                      "`swingstrike log recover` rewrites what is readable"
                      + (" (of one segment file at a time)" if several else "") + "[/]")


def cmd_info(path: Path, as_json: bool, console: Console) -> int:
    """`swingstrike log info`: 0 for a healthy log, 1 for a damaged one, 2 for no log at all."""
    info = log_info(path)
    if as_json:
        print(json.dumps(info, indent=2))
    else:
        print_info(info, console)
    return 1 if info["damaged"] else 0


def print_recover(rep: RecoverReport, console: Console) -> None:
    """What was kept and what was lost, for the terminal."""
    if rep.was_finalised and not rep.bad_units:
        console.print(f"{rep.source} was already a complete log; rewritten anyway")
    console.print(f"[green]kept[/] {rep.kept_messages} messages from {rep.kept_chunks} chunks, "
                  f"log time {_t(rep.start_ns)} .. {_t(rep.end_ns)} s "
                  f"({(rep.end_ns - rep.start_ns) * 1e-9:.3f} s)")
    for topic, n in sorted(rep.kept_topics.items()):
        console.print(f"  {topic}: {n}")
    lost = False
    for u in rep.bad_units:
        lost = True
        console.print(f"[red]lost[/] chunk at offset {u.offset} ({u.status}): log time "
                      f"{_t(u.start_ns)} .. {_t(u.end_ns)} s")
    if rep.orphans:
        lost = True
        console.print(f"[red]lost[/] {rep.orphans} messages whose channel definition was in a "
                      "lost chunk")
    if rep.tail is not None:
        lost = True
        when = (f", log time {_t(rep.tail.start_ns)} .. {_t(rep.tail.end_ns)} s"
                if rep.tail.start_ns is not None else "")
        console.print(f"[red]lost[/] the cut {rep.tail.opcode} record at offset "
                      f"{rep.tail.offset} ({rep.tail.have_bytes} of {rep.tail.need_bytes} "
                      f"bytes written{when})")
    elif rep.lost_bytes:
        lost = True
        console.print(f"[red]lost[/] the last {rep.lost_bytes} bytes: {rep.stop_reason}")
    if not rep.was_finalised:
        console.print("[yellow]not recoverable:[/] messages the recorder held in memory when "
                      "it stopped (up to one flush period) never reached the file")
    elif not lost:
        console.print("nothing was lost")
    console.print(f"wrote {rep.output} ({_size(rep.output.stat().st_size)})")


def cmd_recover(src: Path, out: Path | None, force: bool, console: Console) -> int:
    """`swingstrike log recover`: 0 when written (whatever was lost is printed).

    It rewrites one file: given a directory, its run's first segment; the other segments
    of a log of several are named so that each damaged one can be recovered too.
    """
    segments = find_segments(src)
    src = segments[0]
    print_recover(recover(src, out, force=force), console)
    if len(segments) > 1:
        console.print(f"note: {src.name} is the first of {len(segments)} segment files of its "
                      f"log; only it was rewritten (the others: "
                      + ", ".join(p.name for p in segments[1:]) + ")")
    return 0
