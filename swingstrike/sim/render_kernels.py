"""The simulated camera's projection and its compositing of balls and strings in compiled
code (numba).

The readable versions are ``FieldRenderer.draw_ball_reference`` and
``FieldRenderer.composite_string_reference`` (swingstrike.sim.render: numpy on the pixels
of a bounding box or of a band along a string), ``FieldRenderer.draw_string``'s geometry
and ``PinholeProjection.image_of(camera_coordinates(...))``. These kernels do the same
arithmetic (float32 on pixels, float64 in the geometry), step by step in the same order
(the sum over exposure samples too), so a field is the same to the bit:
tests/sim/test_camera.py renders random scenes both ways and compares them. In numpy
each ball of each field costs a dozen temporary arrays over (samples x box), and the
geometry around them a few dozen calls on 3-vectors; here one call each (the whole of
``draw_ball`` and of ``draw_string``, and the balls' projection at every exposure sample).

Compiled with ``cache=True``: setup-env.sh fills the cache after installing and
:func:`warm_up` loads it at the start of the simulated stand.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def draw_ball_kernel(frame: np.ndarray, gain: np.ndarray, col_centres: np.ndarray,
                     row_centres: np.ndarray, us: np.ndarray, vs: np.ndarray,
                     rs: np.ndarray, r0: int, r1: int, c0: int, c1: int,
                     row_footprint: float, shading_grey: np.float32,
                     base_grey: np.float32) -> None:
    """Composite one ball's mean coverage over its exposure samples into frame[r0:r1,
    c0:c1] in place (float32 frame and gain; us, vs, rs: the samples' image centres and
    radii, px, float32). ``base_grey`` = ball_grey - shading_grey x mean(mu), float32."""
    n = us.shape[0]
    one = np.float32(1.0)
    zero = np.float32(0.0)
    half = np.float32(0.5)
    inv_n = np.float32(1.0 / n)
    interlaced = row_footprint != 1.0
    fp2 = np.float32(row_footprint * row_footprint)
    for r in range(r0, r1):
        for c in range(c0, c1):
            c_sum = zero
            v_sum = zero
            for k in range(n):
                rho = rs[k]
                dx = col_centres[c] - us[k]
                dy = row_centres[r] - vs[k]
                d2 = dx * dx + dy * dy
                d = np.sqrt(d2)
                if interlaced:
                    fp = np.sqrt(dx * dx + fp2 * dy * dy) / d
                    if not math.isfinite(fp):
                        fp = one
                    cov = (rho - d) / fp + half
                else:
                    cov = (rho + half) - d
                cov = min(cov, one)
                cov = max(cov, zero)
                mu = one - d2 / (rho * rho)
                mu = np.sqrt(max(mu, zero))
                grey = mu * shading_grey
                grey = grey + base_grey
                grey = grey * cov
                c_sum = cov if k == 0 else c_sum + cov
                v_sum = grey if k == 0 else v_sum + grey
            c_mean = c_sum * inv_n
            v_mean = v_sum * inv_n
            px = frame[r, c] * (one - c_mean)
            frame[r, c] = px + v_mean * gain[r, c]


@njit(cache=True, nogil=True)
def composite_string_kernel(frame: np.ndarray, gain: np.ndarray, col_centres: np.ndarray,
                            row_centres: np.ndarray, lines: np.ndarray, starts: np.ndarray,
                            run: int, along_rows: bool, ac: np.float32, ar: np.float32,
                            ex: np.float32, ey: np.float32, seg_len: np.float32,
                            wa: np.float32, wq: np.float32, string_grey: np.float32) -> None:
    """Composite a string's coverage into ``run`` consecutive pixels from ``starts[i]`` of
    row ``lines[i]`` (``along_rows``) or of column ``lines[i]``, each pixel once: the line
    from (ac, ar) along the unit (ex, ey) for ``seg_len`` px, ``wa`` px wide at its start
    and ``wq`` at its end."""
    one = np.float32(1.0)
    zero = np.float32(0.0)
    half = np.float32(0.5)
    for i in range(lines.shape[0]):
        for j in range(run):
            if along_rows:
                r = lines[i]
                c = starts[i] + j
            else:
                c = lines[i]
                r = starts[i] + j
            px = col_centres[c] - ac
            py = row_centres[r] - ar
            t = (px * ex + py * ey) / seg_len
            e = abs(py * ex - px * ey)
            tc = min(max(t, zero), one)
            w = half * (wa + (wq - wa) * tc)
            cov = min(e + half, w) - max(e - half, -w)
            cov = min(max(cov, zero), one)
            if not (t >= zero and t <= one):
                cov = cov * zero
            old = frame[r, c]
            frame[r, c] = old + cov * (string_grey * gain[r, c] - old)


@njit(cache=True, nogil=True)
def project_kernel(points_m: np.ndarray, centre_m: np.ndarray, rotation: np.ndarray,
                   focal_px: float, axis_c: float, axis_r: float, ball_radius_m: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``PinholeProjection.image_of(camera_coordinates(points))`` for points (n, 3) m, in the
    same float64 steps: image centres (n, 2) px, image radii (n,) px (NaN behind the camera
    or inside the ball) and depths z_c (n,) m."""
    n = points_m.shape[0]
    uv = np.empty((n, 2))
    rad = np.empty(n)
    depth = np.empty(n)
    r2 = ball_radius_m * ball_radius_m
    for i in range(n):
        d0 = points_m[i, 0] - centre_m[0]
        d1 = points_m[i, 1] - centre_m[1]
        d2 = points_m[i, 2] - centre_m[2]
        x = d0 * rotation[0, 0] + d1 * rotation[1, 0] + d2 * rotation[2, 0]
        y = d0 * rotation[0, 1] + d1 * rotation[1, 1] + d2 * rotation[2, 1]
        z = d0 * rotation[0, 2] + d1 * rotation[1, 2] + d2 * rotation[2, 2]
        depth[i] = z
        inv = focal_px / z if z > 0.0 else np.nan
        uv[i, 0] = axis_c + x * inv
        uv[i, 1] = axis_r + y * inv
        dist2 = x * x + y * y + z * z
        rad[i] = inv * ball_radius_m * np.sqrt(dist2 / (dist2 - r2)) if dist2 > r2 else np.nan
    return uv, rad, depth


@njit(cache=True, nogil=True)
def draw_ball_box_kernel(frame: np.ndarray, gain: np.ndarray, col_centres: np.ndarray,
                         row_centres: np.ndarray, us: np.ndarray, vs: np.ndarray,
                         rs: np.ndarray, width: int, height: int, pad: float,
                         row_footprint: float, shading_grey: np.float32,
                         base_grey: np.float32) -> None:
    """``FieldRenderer.draw_ball`` whole: the bounding box of the samples (us, vs, rs: image
    centres and radii, px, float64), padded by ``pad`` px and clipped to the field, then
    :func:`draw_ball_kernel` on it (nothing when it is wholly outside)."""
    lo_c = us[0] - rs[0]
    hi_c = us[0] + rs[0]
    lo_r = vs[0] - rs[0]
    hi_r = vs[0] + rs[0]
    for k in range(1, us.shape[0]):
        lo_c = min(lo_c, us[k] - rs[k])
        hi_c = max(hi_c, us[k] + rs[k])
        lo_r = min(lo_r, vs[k] - rs[k])
        hi_r = max(hi_r, vs[k] + rs[k])
    c0 = max(math.floor(lo_c - pad), 0)
    c1 = min(math.ceil(hi_c + pad), width)
    r0 = max(math.floor(lo_r - pad), 0)
    r1 = min(math.ceil(hi_r + pad), height)
    if c0 >= c1 or r0 >= r1:
        return
    draw_ball_kernel(frame, gain, col_centres, row_centres, us.astype(np.float32),
                     vs.astype(np.float32), rs.astype(np.float32), r0, r1, c0, c1,
                     row_footprint, shading_grey, base_grey)


@njit(cache=True, nogil=True)
def _camera_point(p0: float, p1: float, p2: float, centre: np.ndarray, rot: np.ndarray
                  ) -> tuple[float, float, float]:
    d0, d1, d2 = p0 - centre[0], p1 - centre[1], p2 - centre[2]
    return (d0 * rot[0, 0] + d1 * rot[1, 0] + d2 * rot[2, 0],
            d0 * rot[0, 1] + d1 * rot[1, 1] + d2 * rot[2, 1],
            d0 * rot[0, 2] + d1 * rot[1, 2] + d2 * rot[2, 2])


@njit(cache=True, nogil=True)
def draw_string_kernel(frame: np.ndarray, gain: np.ndarray, col_centres: np.ndarray,
                       row_centres: np.ndarray, centre_m: np.ndarray, pivot_m: np.ndarray,
                       optical_centre_m: np.ndarray, rotation: np.ndarray, focal_px: float,
                       axis_c: float, axis_r: float, ball_radius_m: float,
                       string_diameter_m: float, min_depth_m: float, width: int, height: int,
                       string_grey: np.float32) -> None:
    """``FieldRenderer.draw_string`` whole (its band along the line), in the same float64
    steps: the attachment and clip points, their images and widths, the segment clipped to
    the field (Liang-Barsky), the band, then :func:`composite_string_kernel`."""
    cx, cy, cz = centre_m[0], centre_m[1], centre_m[2]
    px_, py_, pz_ = pivot_m[0], pivot_m[1], pivot_m[2]
    ux, uy, uz = px_ - cx, py_ - cy, pz_ - cz
    length = math.sqrt(ux * ux + uy * uy + uz * uz)
    if length <= ball_radius_m:
        return
    k = ball_radius_m / length
    a0, a1, a2 = cx + k * ux, cy + k * uy, cz + k * uz
    pa0, pa1, za = _camera_point(a0, a1, a2, optical_centre_m, rotation)
    zp = _camera_point(px_, py_, pz_, optical_centre_m, rotation)[2]
    if za <= min_depth_m:
        return
    s = 1.0 if zp >= min_depth_m else (za - min_depth_m) / (za - zp)
    q0, q1, q2 = a0 + s * (px_ - a0), a1 + s * (py_ - a1), a2 + s * (pz_ - a2)
    pq0, pq1, pq2 = _camera_point(q0, q1, q2, optical_centre_m, rotation)
    ac, ar = axis_c + pa0 * focal_px / za, axis_r + pa1 * focal_px / za
    qc, qr = axis_c + pq0 * focal_px / pq2, axis_r + pq1 * focal_px / pq2
    wa = focal_px * string_diameter_m / za
    wq = focal_px * string_diameter_m / pq2
    # the segment within [0, width] x [0, height] (Liang-Barsky)
    t0, t1 = 0.0, 1.0
    dx, dy = qc - ac, qr - ar
    for side in range(4):
        if side == 0:
            p, q = -dx, ac
        elif side == 1:
            p, q = dx, width - ac
        elif side == 2:
            p, q = -dy, ar
        else:
            p, q = dy, height - ar
        if p == 0.0:
            if q < 0.0:
                return
            continue
        r = q / p
        if p < 0.0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
        if t0 > t1:
            return
    s0c, s0r, s1c, s1r = ac + t0 * dx, ar + t0 * dy, ac + t1 * dx, ar + t1 * dy
    pad = 0.5 * max(wa, wq) + 2.0
    c0 = max(int(math.floor(min(s0c, s1c) - pad)), 0)
    c1 = min(int(math.ceil(max(s0c, s1c) + pad)), width)
    r0 = max(int(math.floor(min(s0r, s1r) - pad)), 0)
    r1 = min(int(math.ceil(max(s0r, s1r) + pad)), height)
    if c0 >= c1 or r0 >= r1:
        return
    ex, ey = qc - ac, qr - ar
    seg_len = math.hypot(ex, ey)
    if seg_len < 1e-9:
        return
    ex, ey = ex / seg_len, ey / seg_len
    run = 2 * int(math.ceil(pad / max(abs(ey), abs(ex)))) + 3
    # a band of `run` pixels in each row (along_rows) or column the line crosses, centred on it
    along_rows = abs(ey) >= abs(ex)
    if along_rows and run < c1 - c0:
        lo, hi, cross_lo, cross_hi = r0, r1, c0, c1
        centres, origin, cross_origin, slope = row_centres, ar, ac, ex / ey
    elif not along_rows and run < r1 - r0:
        lo, hi, cross_lo, cross_hi = c0, c1, r0, r1
        centres, origin, cross_origin, slope = col_centres, ac, ar, ey / ex
    else:                                             # the whole box, row by row
        lo, hi, cross_lo, cross_hi = r0, r1, c0, c1
        centres, origin, cross_origin, slope = row_centres, ar, ac, 0.0
        along_rows, run = True, c1 - c0
    lines = np.arange(lo, hi)
    starts = np.empty(hi - lo, dtype=np.intp)
    for i in range(hi - lo):
        if run == cross_hi - cross_lo:
            starts[i] = cross_lo
            continue
        centre = cross_origin + (np.float64(centres[lo + i]) - origin) * slope
        starts[i] = min(max(np.intp(math.floor(centre)) - run // 2, cross_lo), cross_hi - run)
    f32 = np.float32
    composite_string_kernel(frame, gain, col_centres, row_centres, lines, starts, run,
                            along_rows, f32(ac), f32(ar), f32(ex), f32(ey), f32(seg_len),
                            f32(wa), f32(wq), string_grey)


def warm_up() -> None:
    """Compile (or load from the cache) the kernels before the first field needs them."""
    f = np.zeros((4, 4), dtype=np.float32)
    centres = np.arange(4, dtype=np.float32) + np.float32(0.5)
    s = np.ones(2, dtype=np.float32)
    for footprint in (1.0, 0.5):
        draw_ball_kernel(f, f, centres, centres, s, s, s, 0, 4, 0, 4, footprint,
                         np.float32(1.0), np.float32(1.0))
    idx = np.zeros(1, dtype=np.intp)
    one = np.float32(1.0)
    for along_rows in (True, False):
        composite_string_kernel(f, f, centres, centres, idx, idx, 1, along_rows, one, one, one,
                                one, one, one, one, one)
    project_kernel(np.ones((2, 3)), np.zeros(3), np.eye(3), 1.0, 2.0, 2.0, 0.1)
    d = np.ones(2)
    draw_ball_box_kernel(f, f, centres, centres, d, d, d, 4, 4, 2.0, 1.0, one, one)
    v = np.array([0.0, 0.0, 1.0])
    draw_string_kernel(f, f, centres, centres, v, v * 2.0, np.zeros(3), np.eye(3), 1.0, 2.0,
                       2.0, 0.1, 0.01, 0.3, 4, 4, one)
