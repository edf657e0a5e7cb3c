"""The simulated camera's compositing of balls and strings in compiled code (numba).

The readable versions are ``FieldRenderer.draw_ball_reference`` and
``FieldRenderer.composite_string_reference`` (swingstrike.sim.render: numpy on the pixels
of a bounding box or of a band along a string). These kernels do the same float32 arithmetic, pixel by pixel, in the
same order (the sum over exposure samples too), so a field is the same to the bit:
tests/sim/test_camera.py renders random scenes both ways and compares them. In numpy
each ball of each field costs a dozen temporary arrays over (samples x box); here one
pass over the box (``swingstrike bench --only tracker`` times a render both ways).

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
