"""Conversions between the pure-logic objects and the bus messages (one place for each)."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
from foxglove_schemas_protobuf.Point2_pb2 import Point2
from foxglove_schemas_protobuf.PointsAnnotation_pb2 import PointsAnnotation
from foxglove_schemas_protobuf.CircleAnnotation_pb2 import CircleAnnotation
from foxglove_schemas_protobuf.TextAnnotation_pb2 import TextAnnotation
from google.protobuf.timestamp_pb2 import Timestamp

from swingstrike.estimation.model import KINDS, MotionModel
from swingstrike.msgs import BallObservations, ExperimentCommand, Frame, FrameHeader
from swingstrike.msgs import estimation_pb2 as est
from swingstrike.msgs.planning_pb2 import Operation
from swingstrike.msgs.vision_pb2 import TrackMode
from swingstrike.vision.results import FieldResult, Window

# The paper's three operations: their names (launch.toml, --op, the planner) and codes
# (swingstrike.Operation on the bus).
OPERATION_NAMES = {Operation.OPERATION_TARGET: "target", Operation.OPERATION_BALL: "ball",
                   Operation.OPERATION_COMBO: "combo"}
OPERATION_CODES = {name: code for code, name in OPERATION_NAMES.items()}

KIND_TO_MSG = {"linear": est.MODEL_KIND_LINEAR, "nonlinear": est.MODEL_KIND_NONLINEAR}
MSG_TO_KIND = {v: k for k, v in KIND_TO_MSG.items()}
MODE_TO_MSG = {"search": TrackMode.TRACK_MODE_SEARCH, "predicted": TrackMode.TRACK_MODE_PREDICTED,
               "lost": TrackMode.TRACK_MODE_LOST, "out_of_view": TrackMode.TRACK_MODE_OUT_OF_VIEW}


def trial_start_ns(cmd: ExperimentCommand) -> int:
    """When the trial an ExperimentCommand "reset" starts begins (monotonic ns): its
    ``start_ns`` (the balls are hung then), or its send time when it has none (older logs,
    hand-made commands). Fields exposed before it belong to the previous trial."""
    return int(cmd.start_ns) if cmd.start_ns > 0 else int(cmd.t_ns)


def frame_pixels(frame: Frame) -> np.ndarray:
    """The (H, W) uint8 view of a mono8 Frame; ValueError when it is not one."""
    h = frame.header
    if frame.encoding != "mono8":
        raise ValueError(f"frame {h.seq}: encoding {frame.encoding!r}, expected mono8")
    if h.width == 0 or h.height == 0 or len(frame.data) != h.width * h.height:
        raise ValueError(f"frame {h.seq}: {len(frame.data)} bytes for {h.width}x{h.height}")
    return np.frombuffer(frame.data, dtype=np.uint8).reshape(h.height, h.width)


def model_to_msg(m: MotionModel, out: est.MotionModel, fit_id: int = 0) -> est.MotionModel:
    """Fill a protobuf MotionModel from the estimator's MotionModel."""
    f = m.to_fields()
    out.ball = f["ball"]
    out.kind = KIND_TO_MSG[f["kind"]]
    out.epoch_s = f["epoch_s"]
    out.alpha = f["alpha_per_s"]
    out.omega = f["omega_rad_s"]
    out.rest_x_m = f["rest_x_m"]
    out.rest_y_m = f["rest_y_m"]
    out.params[:] = f["params"]
    out.covariance[:] = f["covariance"]
    out.residual_rms_m = f["residual_rms_m"]
    out.n_measurements = f["n_measurements"]
    out.string_length_m = f["string_length_m"]
    out.first_time_s = f["first_time_s"]
    out.last_time_s = f["last_time_s"]
    out.quad_drag_per_m = f["quad_drag_per_m"]
    out.step_s = f["step_s"]
    out.fit_id = fit_id
    return out


def model_from_msg(msg: est.MotionModel) -> MotionModel:
    """The estimator's MotionModel from its message; ValueError when it is not valid."""
    kind = MSG_TO_KIND.get(msg.kind)
    if kind is None or kind not in KINDS:
        raise ValueError(f"motion model of unknown kind {msg.kind}")
    values = [msg.epoch_s, msg.alpha, msg.omega, msg.rest_x_m, msg.rest_y_m,
              *msg.params, *msg.covariance]
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"motion model of ball {msg.ball} holds NaN or infinity")
    fields = {"kind": kind, "ball": msg.ball, "epoch_s": msg.epoch_s, "alpha_per_s": msg.alpha,
              "omega_rad_s": msg.omega, "params": list(msg.params), "rest_x_m": msg.rest_x_m,
              "rest_y_m": msg.rest_y_m, "covariance": list(msg.covariance),
              "residual_rms_m": msg.residual_rms_m, "n_measurements": msg.n_measurements,
              "first_time_s": msg.first_time_s, "last_time_s": msg.last_time_s,
              "string_length_m": msg.string_length_m, "quad_drag_per_m": msg.quad_drag_per_m}
    if msg.step_s > 0:
        fields["step_s"] = msg.step_s
    return MotionModel.from_fields(fields)


def observations_msg(result: FieldResult, frame_seq: int, exposure_ns: int,
                     pixel_pitch_mm: float, compute_us: float, processed_ns: int) -> BallObservations:
    """BallObservations from one FieldResult of the tracker."""
    msg = BallObservations(frame_seq=frame_seq, exposure_ns=exposure_ns,
                           processed_ns=processed_ns, pixels_read=result.pixels_read,
                           compute_us=compute_us, width_px=result.width_px,
                           height_px=result.height_px)
    for b in result.balls:
        o = msg.balls.add()
        o.ball = b.index
        o.found = bool(b.found and b.usable)
        o.mode = MODE_TO_MSG.get(b.mode, TrackMode.TRACK_MODE_UNKNOWN)
        o.flags = int(b.flags)
        o.area_px = float(b.area_px)
        if b.centre_px is not None:
            o.centre_px.col, o.centre_px.row = b.centre_px
            mm = result.image_plane_mm(b.index, pixel_pitch_mm)
            if mm is not None:
                o.x_mm, o.y_mm = mm
        if b.centre_binary_px is not None:
            o.centre_binary_px.col, o.centre_binary_px.row = b.centre_binary_px
        if b.predicted_px is not None:
            o.has_prediction = True
            o.predicted_px.col, o.predicted_px.row = b.predicted_px
    return msg


_WINDOW_COLOURS = {"strip": (1.0, 0.6, 0.0), "square": (0.2, 0.4, 1.0),
                   "row_band": (0.1, 0.8, 0.2), "col_band": (0.9, 0.1, 0.9)}


def _colour(rgb: tuple[float, float, float], a: float = 1.0) -> Color:
    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


def annotations_msg(result: FieldResult, exposure_ns: int) -> ImageAnnotations:
    """What the tracker saw, for Foxglove: windows read, centres, predictions, labels."""
    stamp = Timestamp(seconds=exposure_ns // 1_000_000_000, nanos=exposure_ns % 1_000_000_000)
    ann = ImageAnnotations()
    for win in result.windows:
        rgb = _WINDOW_COLOURS.get(win.kind, (0.5, 0.5, 0.5))
        x0, y0, x1, y1 = win.col0, win.row0, win.col0 + win.width, win.row0 + win.height
        pts = ann.points.add(timestamp=stamp, type=PointsAnnotation.LINE_LOOP,
                             outline_color=_colour(rgb), thickness=1.0)
        for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
            pts.points.append(Point2(x=float(x), y=float(y)))
    for b in result.balls:
        if b.predicted_px is not None:
            ann.circles.add(timestamp=stamp, position=Point2(x=b.predicted_px[0], y=b.predicted_px[1]),
                            diameter=8.0, thickness=1.0, outline_color=_colour((1.0, 0.5, 0.0)))
        if b.centre_px is not None:
            c = ann.points.add(timestamp=stamp, type=PointsAnnotation.POINTS,
                               outline_color=_colour((1.0, 0.0, 0.0)), thickness=4.0)
            c.points.append(Point2(x=b.centre_px[0], y=b.centre_px[1]))
            ann.texts.add(timestamp=stamp, position=Point2(x=b.centre_px[0] + 12, y=b.centre_px[1] - 12),
                          text=f"ball {b.index + 1} {b.mode}", font_size=12.0,
                          text_color=_colour((1.0, 0.0, 0.0)),
                          background_color=_colour((1.0, 1.0, 1.0), 0.6))
    return ann


# ---- annotations as bytes, built from cached pieces (the tracker's hot path) --------------
#
# Protobuf's wire format: a message is its fields in field-number order, each as a tag and,
# for a message field, its length and its bytes; a repeated field is its elements one after
# the other. Every foxglove annotation starts with its timestamp (field 1), so an annotation
# is  timestamp field + the bytes of the same annotation without it.  Those rest bytes
# depend only on the window (or the ball's centre and mode), so a search strip's are made
# once per run, and the field's timestamp is serialised once per field, not ~20 times.
# tests/vision/test_wire_annotations.py checks the result against annotations_msg.

_CIRCLES_TAG = b"\x0a"     # ImageAnnotations.circles = 1, length-delimited
_POINTS_TAG = b"\x12"      # ImageAnnotations.points = 2
_TEXTS_TAG = b"\x1a"       # ImageAnnotations.texts = 3
_TIMESTAMP_TAG = b"\x0a"   # {Points,Circle,Text}Annotation.timestamp = 1


def varint(value: int) -> bytes:
    """A non-negative int as a protobuf base-128 varint."""
    out = bytearray()
    while value > 0x7F:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


_FRAME_DATA_TAG = b"\x1a"   # Frame.data: field 3, wire type 2 (length-delimited)


def frame_payload(header: FrameHeader, encoding: str, pixels: bytes | memoryview) -> bytes:
    """The serialised swingstrike.Frame(header, encoding, data=pixels), byte for byte what
    ``Frame.SerializeToString()`` gives (fields in number order, data last), without
    copying the pixels into a message first."""
    head = Frame(header=header, encoding=encoding).SerializeToString()
    if not len(pixels):
        return head                    # proto3 leaves an empty bytes field out
    return b"".join((head, _FRAME_DATA_TAG, varint(len(pixels)), pixels))


def _length_delimited(tag: bytes, payload: bytes) -> bytes:
    return tag + varint(len(payload)) + payload


def _window_template(rgb: tuple[float, float, float]) -> PointsAnnotation:
    pts = PointsAnnotation(type=PointsAnnotation.LINE_LOOP, outline_color=_colour(rgb),
                           thickness=1.0)
    for _ in range(4):
        pts.points.add()
    return pts


_WINDOW_TEMPLATES = {kind: _window_template(rgb) for kind, rgb in _WINDOW_COLOURS.items()}
_OTHER_WINDOW = _window_template((0.5, 0.5, 0.5))


@lru_cache(maxsize=4096)
def _window_rest(win: Window) -> bytes:
    """A window's LINE_LOOP PointsAnnotation without its timestamp, serialised (cached:
    the search strips are the same every field)."""
    pts = _WINDOW_TEMPLATES.get(win.kind, _OTHER_WINDOW)
    x0, y0, x1, y1 = win.col0, win.row0, win.col0 + win.width, win.row0 + win.height
    for point, (x, y) in zip(pts.points, ((x0, y0), (x1, y0), (x1, y1), (x0, y1))):
        point.x = float(x)
        point.y = float(y)
    return pts.SerializeToString()


_PREDICTION_CIRCLE = CircleAnnotation(diameter=8.0, thickness=1.0,
                                      outline_color=_colour((1.0, 0.5, 0.0)))
_CENTRE_POINT = PointsAnnotation(type=PointsAnnotation.POINTS,
                                 outline_color=_colour((1.0, 0.0, 0.0)), thickness=4.0)
_CENTRE_POINT.points.add()
_LABEL = TextAnnotation(font_size=12.0, text_color=_colour((1.0, 0.0, 0.0)),
                        background_color=_colour((1.0, 1.0, 1.0), 0.6))


def annotations_bytes(result: FieldResult, exposure_ns: int) -> bytes:
    """``annotations_msg(result, exposure_ns).SerializeToString()``, built from cached pieces.

    The same bytes (tested); what the tracker process publishes every field.
    """
    stamp = Timestamp(seconds=exposure_ns // 1_000_000_000, nanos=exposure_ns % 1_000_000_000)
    head = _length_delimited(_TIMESTAMP_TAG, stamp.SerializeToString())
    circles: list[bytes] = []
    points = [_length_delimited(_POINTS_TAG, head + _window_rest(win)) for win in result.windows]
    texts: list[bytes] = []
    for b in result.balls:
        if b.predicted_px is not None:
            position = _PREDICTION_CIRCLE.position
            position.x, position.y = b.predicted_px
            circles.append(_length_delimited(_CIRCLES_TAG,
                                             head + _PREDICTION_CIRCLE.SerializeToString()))
        if b.centre_px is not None:
            col, row = b.centre_px
            point = _CENTRE_POINT.points[0]
            point.x, point.y = col, row
            points.append(_length_delimited(_POINTS_TAG, head + _CENTRE_POINT.SerializeToString()))
            position = _LABEL.position
            position.x, position.y = col + 12, row - 12
            _LABEL.text = f"ball {b.index + 1} {b.mode}"
            texts.append(_length_delimited(_TEXTS_TAG, head + _LABEL.SerializeToString()))
    return b"".join(circles + points + texts)
