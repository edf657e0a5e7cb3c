"""Top view of one planned strike (like the paper's figures 3-5), drawn with OpenCV."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from swingstrike.estimation.model import MotionModel, positions
from swingstrike.planning.geometry import StandGeometry, bisector_plane
from swingstrike.planning.outcome import ball2_after_collision, ball_centres, post_impact_model
from swingstrike.planning.plan import Plan
from swingstrike.refusal import Refusal

_WHITE = (255, 255, 255)
_GRID = (232, 232, 232)
_AXIS = (190, 190, 190)
_BLACK = (30, 30, 30)
_BALL1 = (200, 90, 20)      # BGR: blue
_BALL2 = (40, 140, 40)      # green
_TARGET = (30, 30, 200)     # red
_RACKET = (20, 120, 230)    # orange
_PLANE = (170, 120, 170)
_ARM = (90, 90, 90)


@dataclass(frozen=True)
class PlotView:
    """The drawn window of the stand's horizontal plane: x in [x_min, x_max], y in
    [y_min, y_max] (m), ``px_per_m`` pixels per metre, x to the right and y up."""

    x_min: float = -0.85
    x_max: float = 0.85
    y_min: float = -0.80
    y_max: float = 0.60
    px_per_m: float = 520.0

    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return (int(round((self.x_max - self.x_min) * self.px_per_m)),
                int(round((self.y_max - self.y_min) * self.px_per_m)))

    def px(self, x: float, y: float) -> tuple[int, int]:
        """Pixel (col, row) of the stand point (x, y)."""
        return (int(round((x - self.x_min) * self.px_per_m)),
                int(round((self.y_max - y) * self.px_per_m)))


def _poly(img: np.ndarray, view: PlotView, xy: np.ndarray, color: tuple[int, int, int],
          thickness: int = 1, dashed: bool = False) -> None:
    pts = np.array([view.px(float(x), float(y)) for x, y in xy], dtype=np.int32)
    if len(pts) < 2:
        return
    if not dashed:
        cv2.polylines(img, [pts], False, color, thickness, cv2.LINE_AA)
        return
    for i in range(0, len(pts) - 1, 2):
        cv2.line(img, tuple(pts[i]), tuple(pts[i + 1]), color, thickness, cv2.LINE_AA)


def _cross(img: np.ndarray, view: PlotView, x: float, y: float, color: tuple[int, int, int],
           size: int = 7) -> None:
    c, r = view.px(x, y)
    cv2.line(img, (c - size, r), (c + size, r), color, 1, cv2.LINE_AA)
    cv2.line(img, (c, r - size), (c, r + size), color, 1, cv2.LINE_AA)


def _text(img: np.ndarray, view: PlotView, x: float, y: float, s: str,
          color: tuple[int, int, int] = _BLACK, dx: int = 6, dy: int = -6) -> None:
    c, r = view.px(x, y)
    cv2.putText(img, s, (c + dx, r + dy), cv2.FONT_HERSHEY_SIMPLEX, 0.42, color, 1, cv2.LINE_AA)


def draw_plan(models: Sequence[MotionModel], stand: StandGeometry, operation: str,
              t_now_s: float, result: Plan | Refusal, horizon_s: float = 4.0,
              arm_base_xy: tuple[float, float] | None = None,
              view: PlotView | None = None, restitution: float = 0.70) -> np.ndarray:
    """BGR image of one trial seen from above.

    Draws the grid (0.1 m), the balls' rest points (crosses) and predicted paths from
    ``t_now_s`` over ``horizon_s`` (or up to t_s), the target, and for a plan: ball 1 at
    t_s with the strike line from P0 to P1 (thick, orange), the contact point and the
    normal, ball 2 at the collision, the bisecting plane ("ball"), and the predicted
    motion after the impact (dashed; "combo": ball 2's too, after a collision with ball-ball
    ``restitution``). A refusal is written in the title.
    """
    v = view or PlotView()
    w, h = v.size()
    img = np.full((h, w, 3), 255, dtype=np.uint8)
    for gx in np.arange(math.ceil(v.x_min * 10) / 10, v.x_max + 1e-9, 0.1):
        cv2.line(img, v.px(gx, v.y_min), v.px(gx, v.y_max), _GRID, 1)
    for gy in np.arange(math.ceil(v.y_min * 10) / 10, v.y_max + 1e-9, 0.1):
        cv2.line(img, v.px(v.x_min, gy), v.px(v.x_max, gy), _GRID, 1)
    cv2.line(img, v.px(v.x_min, 0.0), v.px(v.x_max, 0.0), _AXIS, 1)
    cv2.line(img, v.px(0.0, v.y_min), v.px(0.0, v.y_max), _AXIS, 1)
    _text(img, v, v.x_max - 0.06, 0.0, "x", _AXIS)
    _text(img, v, 0.0, v.y_max - 0.04, "y", _AXIS)
    plan = result if isinstance(result, Plan) else None
    t_end = plan.t_collision_s if plan is not None else t_now_s + horizon_s
    t_end = max(t_end, t_now_s + 0.5)
    colors = (_BALL1, _BALL2)
    radius_px = [max(2, int(round(b.radius_m * v.px_per_m))) for b in stand.balls]
    for i, m in enumerate(models[:2]):
        ts = np.linspace(t_now_s, t_end, max(50, int((t_end - t_now_s) * 60)))
        xy = positions(m, ts)
        _poly(img, v, xy, colors[i], 1)
        _cross(img, v, m.rest_x_m, m.rest_y_m, colors[i])
        _text(img, v, m.rest_x_m, m.rest_y_m, f"rest {i + 1}", colors[i], dx=8, dy=-8)
        c, r = v.px(float(xy[0, 0]), float(xy[0, 1]))
        cv2.circle(img, (c, r), radius_px[i], colors[i], 1, cv2.LINE_AA)
        _text(img, v, float(xy[0, 0]), float(xy[0, 1]), "now", colors[i])
    tgt = stand.targets_m.get(operation) if operation in ("target", "combo") else None
    if tgt is not None:
        c, r = v.px(tgt[0], tgt[1])
        cv2.circle(img, (c, r), max(2, int(round(stand.target_radius_m * v.px_per_m))),
                   _TARGET, -1, cv2.LINE_AA)
        _text(img, v, tgt[0], tgt[1], "target", _TARGET)
    if operation == "ball" and len(models) >= 2:
        (mx, my), cpl = bisector_plane((models[0].rest_x_m, models[0].rest_y_m),
                                       (models[1].rest_x_m, models[1].rest_y_m))
        p0 = np.array([mx * cpl, my * cpl])
        d = np.array([-my, mx])
        seg = np.array([p0 + s * d for s in np.linspace(-1.0, 1.0, 60)])
        _poly(img, v, seg, _PLANE, 1, dashed=True)
        _text(img, v, float(p0[0]), v.y_min + 0.03, "bisecting plane", _PLANE)
    if arm_base_xy is not None:
        c, r = v.px(*arm_base_xy)
        cv2.rectangle(img, (c - 9, r - 9), (c + 9, r + 9), _ARM, 2)
        _text(img, v, arm_base_xy[0], arm_base_xy[1], "arm column", _ARM, dy=22)
    title = f"{operation}: "
    if plan is not None:
        m1 = models[0]
        b = plan.impact_point_m
        c, r = v.px(float(b[0]), float(b[1]))
        cv2.circle(img, (c, r), radius_px[0], _BALL1, 2, cv2.LINE_AA)
        _text(img, v, float(b[0]), float(b[1]), "ball 1 at t_s", _BALL1, dx=-105, dy=-18)
        _poly(img, v, np.array([plan.p0_m[:2], plan.p1_m[:2]]), _RACKET, 3)
        for name, p in (("P0", plan.p0_m), ("P1", plan.p1_m)):
            pc = v.px(float(p[0]), float(p[1]))
            cv2.circle(img, pc, 4, _RACKET, -1, cv2.LINE_AA)
            _text(img, v, float(p[0]), float(p[1]), name, _RACKET, dx=6, dy=14)
        cc = v.px(float(plan.contact_point_m[0]), float(plan.contact_point_m[1]))
        cv2.drawMarker(img, cc, _BLACK, cv2.MARKER_TILTED_CROSS, 8, 1)
        u = plan.strike_direction
        ext = np.array([b[:2] - 0.6 * u[:2], b[:2] + 0.9 * u[:2]])
        _poly(img, v, np.linspace(ext[0], ext[1], 60), _RACKET, 1, dashed=True)
        tip = b[:2] + 0.12 * plan.normal[:2] / max(1e-9, float(np.linalg.norm(plan.normal[:2])))
        cv2.arrowedLine(img, (c, r), v.px(float(tip[0]), float(tip[1])), _BLACK, 1,
                        cv2.LINE_AA, tipLength=0.25)
        d1 = (float(b[0] - m1.rest_x_m), float(b[1] - m1.rest_y_m))
        va = plan.ball_velocity_after_m_s
        post = post_impact_model(m1, plan.t_s, d1[0], d1[1], float(va[0]), float(va[1]))
        t_post = plan.t_collision_s + 0.15 if operation != "target" else plan.t_s + 1.2
        xy = positions(post, np.linspace(plan.t_s, t_post, 90))
        _poly(img, v, xy, _BALL1, 1, dashed=True)
        tc = plan.errors.contact_time_s
        if operation == "combo" and math.isfinite(tc) and len(models) >= 2:
            tca = np.array([tc])
            q1 = ball_centres(post, stand.balls[0], tca)[0]
            q2 = ball_centres(models[1], stand.balls[1], tca)[0]
            post2 = ball2_after_collision(post, models[1], tc, q1, q2, stand,
                                          restitution)
            xy2 = positions(post2, np.linspace(tc, tc + 1.2, 90))
            _poly(img, v, xy2, _BALL2, 1, dashed=True)
        if np.all(np.isfinite(plan.ball2_point_m)):
            b2 = plan.ball2_point_m
            c2 = v.px(float(b2[0]), float(b2[1]))
            cv2.circle(img, c2, radius_px[1], _BALL2, 2, cv2.LINE_AA)
            _text(img, v, float(b2[0]), float(b2[1]), "ball 2 at t_s + tau", _BALL2, dx=10)
        e = plan.errors
        title += (f"t_s = now + {plan.t_s - t_now_s:.2f} s, tau = {plan.tau_s:.2f} s, "
                  f"V = {plan.racket_speed_m_s:.2f} m/s, slack {plan.slack_s:.2f} s, "
                  f"expected miss {e.miss_m * 1e3:+.0f} mm")
        if operation == "combo":
            title += f", target miss {e.target_miss_m * 1e3:+.0f} mm"
        if operation == "ball":
            title += f", plane {e.plane_distance_m * 1e3:.0f} mm"
    else:
        assert isinstance(result, Refusal)
        title += f"refused ({result.reason.value})"
    cv2.rectangle(img, (0, 0), (w, 24), (245, 245, 245), -1)
    cv2.putText(img, title, (8, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.45, _BLACK, 1, cv2.LINE_AA)
    legend = [("ball 1 path", _BALL1), ("ball 2 path", _BALL2), ("strike line P0-P1", _RACKET),
              ("target", _TARGET)]
    for k, (name, col) in enumerate(legend):
        y0 = h - 12 - 16 * (len(legend) - 1 - k)
        cv2.line(img, (10, y0 - 4), (34, y0 - 4), col, 2, cv2.LINE_AA)
        cv2.putText(img, name, (40, y0), cv2.FONT_HERSHEY_SIMPLEX, 0.4, _BLACK, 1, cv2.LINE_AA)
    return img


def save_png(path: str, image: np.ndarray) -> None:
    """Write an image to a PNG file (the only I/O of this module)."""
    if not cv2.imwrite(path, image):
        raise OSError(f"could not write {path}")


def main(argv: Sequence[str] | None = None) -> None:
    """Render the worked example of each operation to <dir>/plan_<operation>.png
    (default dir: docs/img under the current directory):
    ``python -m swingstrike.tools.plan_plot [dir]``."""
    import sys
    from pathlib import Path

    from swingstrike.arm.puma560 import Puma560
    from swingstrike.tools.bench.planning import example_models, ready_configuration
    from swingstrike.planning.config import PlannerConfig
    from swingstrike.planning.planner import StrikePlanner

    args = list(sys.argv[1:] if argv is None else argv)
    out = Path(args[0] if args else "docs/img")
    out.mkdir(parents=True, exist_ok=True)
    arm = Puma560()
    stand = StandGeometry.default()
    q0 = ready_configuration(arm)
    base = arm.base_to_stand_point(np.zeros(3))
    for op in ("target", "ball", "combo"):
        models = example_models(op)
        planner = StrikePlanner(PlannerConfig(), arm, stand)
        result = planner.plan(models, op, 0.0, q0)
        img = draw_plan(models, stand, op, 0.0, result, arm_base_xy=(float(base[0]),
                                                                     float(base[1])))
        path = out / f"plan_{op}.png"
        save_png(str(path), img)
        print(f"{path}: {'plan' if isinstance(result, Plan) else result.reason.value}")


if __name__ == "__main__":
    main()
