"""`swingstrike log render`: one recorded frame with its foxglove.ImageAnnotations drawn over it, as a PNG."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from rich.console import Console

from swingstrike.logs.decoding import SchemaDecoder
from swingstrike.logs.frames import image_topic_for, iter_restored
from swingstrike.logs.merged import iter_ordered, scan_log
from swingstrike.logs.reader import LogScan
from swingstrike.logs.segments import LogError

FRAME_SCHEMA = "swingstrike.Frame"
ANNOTATIONS_SCHEMA = "foxglove.ImageAnnotations"
_SHIFT = 4                       # cv2 fixed-point bits: drawing at 1/16 px
_ONE = 1 << _SHIFT
_POINTS, _LINE_LOOP, _LINE_STRIP, _LINE_LIST = 1, 2, 3, 4


def annotations_topic_for(frames_topic: str) -> str:
    """ss/camera/cam0/frames -> ss/camera/cam0/annotations."""
    head, sep, last = frames_topic.rpartition("/")
    return f"{head}/annotations" if sep and last == "frames" else f"{frames_topic}/annotations"


@dataclass
class Rendered:
    """A rendered frame and what went into it."""

    image: np.ndarray               # BGR, (height*scale, width*scale, 3)
    frame_index: int
    frame_count: int
    seq: int
    exposure_ns: int                # the frame's data time (publish_time in the log)
    annotation_dt_s: float | None   # annotation time minus frame time, None when none used
    drawn: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def _bgr(color: Any) -> tuple[tuple[int, int, int], float]:
    """foxglove.Color (r, g, b, a in 0..1) -> cv2 BGR and alpha."""
    def c(v: float) -> int:
        return int(round(min(max(v, 0.0), 1.0) * 255))

    return (c(color.b), c(color.g), c(color.r)), min(max(color.a, 0.0), 1.0)


def _fx(v: float, scale: int) -> int:
    """An image coordinate (pixel corners at integers) -> cv2 fixed point at the output scale.

    cv2 puts integer coordinates at pixel centres, so the corner-based coordinate u
    is drawn at u*scale - 0.5.
    """
    return int(round((v * scale - 0.5) * _ONE))


def _blend(img: np.ndarray, alpha: float, draw: Any) -> None:
    """Run ``draw(target)`` opaquely, or through an overlay blended with ``alpha``."""
    if alpha >= 1.0:
        draw(img)
        return
    overlay = img.copy()
    draw(overlay)
    cv2.addWeighted(overlay, alpha, img, 1.0 - alpha, 0.0, dst=img)


def draw_annotations(img: np.ndarray, ann: Any, scale: int) -> dict[str, int]:
    """Draw a foxglove.ImageAnnotations (circles, points, line loops/strips/lists, texts) on ``img``."""
    drawn = {"circles": 0, "points": 0, "lines": 0, "texts": 0}
    for circle in ann.circles:
        centre = (_fx(circle.position.x, scale), _fx(circle.position.y, scale))
        radius = int(round(circle.diameter * 0.5 * scale * _ONE))
        thick = max(1, int(round(circle.thickness * scale)))
        fill, fa = _bgr(circle.fill_color)
        line, la = _bgr(circle.outline_color)
        if fa > 0:
            _blend(img, fa, lambda t, c=centre, r=radius, f=fill:
                   cv2.circle(t, c, r, f, -1, cv2.LINE_AA, _SHIFT))
        if la > 0:
            _blend(img, la, lambda t, c=centre, r=radius, o=line, k=thick:
                   cv2.circle(t, c, r, o, k, cv2.LINE_AA, _SHIFT))
        drawn["circles"] += 1
    for pa in ann.points:
        pts = np.array([[_fx(p.x, scale), _fx(p.y, scale)] for p in pa.points], np.int32)
        if len(pts) == 0:
            continue
        thick = max(1, int(round(pa.thickness * scale)))
        colour, alpha = _bgr(pa.outline_color)
        if pa.type == _POINTS:
            per_point = len(pa.outline_colors) == len(pts)
            radius = max(_ONE, int(round(max(pa.thickness, 1.0) * 0.5 * scale * _ONE)))
            for k, p in enumerate(pts):
                col, a = _bgr(pa.outline_colors[k]) if per_point else (colour, alpha)
                if a > 0:
                    _blend(img, a, lambda t, c=(int(p[0]), int(p[1])), co=col:
                           cv2.circle(t, c, radius, co, -1, cv2.LINE_AA, _SHIFT))
            drawn["points"] += len(pts)
            continue
        if pa.type == _LINE_LOOP:
            fill, fa = _bgr(pa.fill_color)
            if fa > 0 and len(pts) >= 3:
                _blend(img, fa, lambda t, q=pts, f=fill:
                       cv2.fillPoly(t, [q], f, cv2.LINE_AA, _SHIFT))
            segments = [pts]
            closed = True
        elif pa.type == _LINE_LIST:
            segments = [pts[k:k + 2] for k in range(0, len(pts) - 1, 2)]
            closed = False
        else:                     # LINE_STRIP (and UNKNOWN, drawn as a strip)
            segments = [pts]
            closed = False
        if alpha > 0:
            _blend(img, alpha, lambda t, s=segments, c=colour, cl=closed:
                   cv2.polylines(t, s, cl, c, thick, cv2.LINE_AA, _SHIFT))
        drawn["lines"] += 1
    for text in ann.texts:
        font_scale = max(text.font_size, 4.0) * scale / 30.0   # font_size is the em, in px
        x = int(round(text.position.x * scale))
        y = int(round(text.position.y * scale))
        (w, h), base = cv2.getTextSize(text.text, cv2.FONT_HERSHEY_SIMPLEX, font_scale, 1)
        bg, ba = _bgr(text.background_color)
        if ba > 0:
            _blend(img, ba, lambda t, b=bg:
                   cv2.rectangle(t, (x, y - h - 2), (x + w + 2, y + base), b, -1))
        fg, fa = _bgr(text.text_color)
        if fa > 0:
            _blend(img, fa, lambda t, f=fg:
                   cv2.putText(t, text.text, (x + 1, y), cv2.FONT_HERSHEY_SIMPLEX, font_scale,
                               f, max(1, scale // 2), cv2.LINE_AA))
        drawn["texts"] += 1
    return drawn


def _channels(scan: LogScan, topic: str, want: str) -> list[int]:
    ids = [cid for cid, ch in scan.channels.items() if ch.topic == topic]
    if not ids:
        raise LogError(f"{scan.path}: no topic {topic}; the log has: {', '.join(scan.topics())}")
    good = [cid for cid in ids if (s := scan.schema_of(scan.channels[cid])) and s.name == want]
    if not good:
        names = {s.name for cid in ids if (s := scan.schema_of(scan.channels[cid]))}
        raise LogError(f"{topic} carries {', '.join(sorted(names)) or 'no schema'}, "
                       f"not {want}")
    return good


def render(path: str | Path, topic: str = "ss/camera/cam0/frames", index: int = 0, *,
           annotations_topic: str | None = None, scale: int = 2,
           max_dt_s: float = 0.1) -> Rendered:
    """Decode frame ``index`` (log-time order; negative counts from the end) and draw its annotations.

    The annotations are the message of ``annotations_topic`` whose data time
    (publish_time) is nearest the frame's; none is drawn when the nearest is further
    than ``max_dt_s`` away. Everything is decoded with the log's own schemas.
    """
    if scale < 1:
        raise LogError(f"--scale must be >= 1, got {scale}")
    scan = scan_log(path)
    decoder = SchemaDecoder()
    frame_ids = _channels(scan, topic, FRAME_SCHEMA)
    count = sum(scan.stats[c].messages for c in frame_ids if c in scan.stats)
    if count == 0:
        raise LogError(f"{topic}: no readable frame in {scan.path}")
    k = index + count if index < 0 else index
    if not 0 <= k < count:
        raise LogError(f"{topic} has {count} frames in {scan.path}; --index must be in "
                       f"0..{count - 1} (or -{count}..-1)")
    found = None
    for pos, (ch, msg) in enumerate(iter_restored(scan, frame_ids)):  # pixels put back
        if pos == k:
            found = (ch, msg)
            break
    assert found is not None
    ch, msg = found
    schema = scan.schema_of(ch)
    assert schema is not None
    try:
        frame = decoder.decode(schema, msg.data)
    except Exception as exc:  # noqa: BLE001 - DecodeError or a broken schema (SchemaError)
        raise LogError(f"{topic} frame {k}: does not decode ({exc})") from None
    h = frame.header  # type: ignore[attr-defined]
    w, hgt = int(h.width), int(h.height)
    if frame.encoding not in ("mono8", ""):  # type: ignore[attr-defined]
        raise LogError(f"{topic} frame {k}: encoding {frame.encoding!r}; only mono8 is "  # type: ignore[attr-defined]
                       "rendered")
    if w * hgt and not frame.data:  # type: ignore[attr-defined]
        raise LogError(f"{topic} frame {k}: recorded header-only and its pixels are not in "
                       f"{image_topic_for(topic)} (foxglove.RawImage at the same time)")
    if w * hgt == 0 or len(frame.data) != w * hgt:  # type: ignore[attr-defined]
        raise LogError(f"{topic} frame {k}: {len(frame.data)} bytes of pixels for "  # type: ignore[attr-defined]
                       f"{w}x{hgt} mono8")
    grey = np.frombuffer(frame.data, np.uint8).reshape(hgt, w)  # type: ignore[attr-defined]
    img = cv2.cvtColor(cv2.resize(grey, (w * scale, hgt * scale),
                                  interpolation=cv2.INTER_NEAREST), cv2.COLOR_GRAY2BGR)
    out = Rendered(image=img, frame_index=k, frame_count=count, seq=int(h.seq),
                   exposure_ns=msg.publish_time, annotation_dt_s=None)
    ann_topic = annotations_topic or annotations_topic_for(topic)
    ann_ids = [cid for cid, c in scan.channels.items() if c.topic == ann_topic]
    if not ann_ids:
        if annotations_topic is not None:
            raise LogError(f"{scan.path}: no topic {ann_topic}; the log has: "
                           + ", ".join(scan.topics()))
        out.warnings.append(f"no {ann_topic} in the log: frame drawn without annotations")
        return out
    ann_ids = _channels(scan, ann_topic, ANNOTATIONS_SCHEMA)
    best = None
    for ach, amsg in iter_ordered(scan, ann_ids):
        dt = amsg.publish_time - msg.publish_time
        if best is None or abs(dt) < abs(best[0]):
            best = (dt, ach, amsg)
    if best is None:
        out.warnings.append(f"{ann_topic} holds no readable message: no annotations drawn")
        return out
    dt, ach, amsg = best
    if abs(dt) * 1e-9 > max_dt_s:
        out.warnings.append(f"nearest {ann_topic} message is {dt * 1e-9:+.3f} s from the frame "
                            f"(more than --max-dt {max_dt_s:g} s): no annotations drawn")
        return out
    aschema = scan.schema_of(ach)
    assert aschema is not None
    try:
        ann = decoder.decode(aschema, amsg.data)
    except Exception as exc:  # noqa: BLE001
        out.warnings.append(f"{ann_topic} message does not decode ({exc}): no annotations drawn")
        return out
    out.annotation_dt_s = dt * 1e-9
    out.drawn = draw_annotations(img, ann, scale)
    return out


def default_output(log: Path, index: int) -> Path:
    return Path(f"{log.stem}-frame{index}.png")


def cmd_render(log: Path, topic: str, index: int, output: Path | None,
               annotations_topic: str | None, scale: int, max_dt_s: float,
               console: Console, err: Console) -> int:
    """`swingstrike log render`: writes the PNG; 0 on success."""
    out = output or default_output(log, index)
    if out.suffix.lower() != ".png":
        raise LogError(f"{out}: the output must be a .png file")
    r = render(log, topic, index, annotations_topic=annotations_topic, scale=scale,
               max_dt_s=max_dt_s)
    for w in r.warnings:
        err.print(f"[yellow]warning:[/] {w}", highlight=False)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        ok = cv2.imwrite(str(out), r.image)
    except (OSError, cv2.error) as exc:
        raise LogError(f"cannot write {out}: {exc}") from None
    if not ok:
        raise LogError(f"cannot write {out}")
    what = ", ".join(f"{n} {k}" for k, n in r.drawn.items() if n) or "no annotations"
    dt = "" if r.annotation_dt_s is None else f" (annotations {r.annotation_dt_s * 1e3:+.1f} ms)"
    console.print(f"frame {r.frame_index} of {r.frame_count} on {topic} (seq {r.seq}): "
                  f"{what}{dt} -> {out} ({r.image.shape[1]}x{r.image.shape[0]})",
                  highlight=False)
    return 0
