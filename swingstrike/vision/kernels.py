"""The tracker's window kernels in compiled code (numba): predicted bands and search strips.

The readable versions are ``WindowReader.measure_bands_reference`` and
``WindowReader.scan_strip`` (numpy and plain Python); these kernels do the same arithmetic,
in the same order, for the hot path: a predicted field reads four windows of 96 pixels, a
search up to 35 strips of 440, and in numpy each step on such small arrays costs a call
(~0.8 us) whatever its size. tests/vision/test_kernels.py checks that both give the same
results on rendered fields.

The same order of operations matters because replays must reproduce a run byte for byte:
- a band line's coverage weight is ``(w_0 + w_1) + w_2`` over the band's width (numpy's
  reduction over a non-contiguous axis), and the centroid sums run from the window's
  first line to its last from 0.0 (Python's ``sum`` on 3.11);
- a strip row's weight and a strip's total are numpy's pairwise sums (:func:`_pairwise`)
  of the complex table entries along the row and of the rows' weights.

(On Python >= 3.12 ``sum`` of floats is compensated, so there the reference's centres may
differ from the kernel's in the last bits; the kernel's are the ones the tracker uses.)

Compiled with ``cache=True``: setup-env.sh fills the cache after installing, and
:func:`warm_up` loads the machine code at a process's start (~0.5 s, and ~0.5 s to import
numba) instead of compiling it (~10 s) at its first field.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Columns of the kernel's integer output, one row per window.
I_ORIGIN = 0       # first pixel along the band (field coordinate)
I_ACROSS = 1       # first pixel across the band
I_FIRST = 2        # component's first line, from the window's first pixel
I_END = 3          # one past its last line
I_AREA = 4         # dark pixels in the component
I_RUNS = 5         # components (runs of lines with a dark pixel) in the window; 0: none
I_TOUCHES = 6      # 1: the component reaches a window end that is not the field's border
I_SUBPIXEL_OK = 7  # 1: the coverage weights summed to more than a quarter of the area
N_INT = 8
# Columns of the float output.
F_BINARY = 0       # binary centroid along the band, px
F_SUBPIXEL = 1     # coverage-weighted centroid along the band, px
N_FLOAT = 2


@njit(cache=True, nogil=True)
def measure_bands_kernel(key_flat: np.ndarray, image_flat: np.ndarray, weight_table: np.ndarray,
                         dark_table: np.ndarray, requests: np.ndarray, geometry: np.ndarray,
                         out_int: np.ndarray, out_float: np.ndarray) -> None:
    """Measure every requested band; writes row k of ``out_int`` / ``out_float`` for request k.

    key_flat: 256 x background (uint16, the field flattened); image_flat: the field (uint8);
    weight_table / dark_table: the coverage weight (float64) and binary darkness (uint8)
    indexed by 256 B + I; requests (n, 3) float64: col, row, along_rows (1: 32 x 3, 0: 3 x 32);
    geometry int64: width_px, height_px, band_length, band_width, subpixel_margin, subpixel.
    """
    w = geometry[0]
    h = geometry[1]
    length = geometry[2]
    width = geometry[3]
    margin = geometry[4]
    subpixel = geometry[5] != 0
    half_along = 0.5 * length - 0.5
    half_across = 0.5 * width - 0.5
    counts = np.zeros(length, dtype=np.int64)
    weights = np.zeros(length, dtype=np.float64)
    for k in range(requests.shape[0]):
        along_rows = requests[k, 2] != 0.0
        if along_rows:                      # 32 x 3: along a row, gives the column
            a = requests[k, 0]
            c = requests[k, 1]
            along_max = w - length
            across_max = h - width
            step_along = 1
            step_across = w
        else:                               # 3 x 32: along a column, gives the row
            a = requests[k, 1]
            c = requests[k, 0]
            along_max = h - length
            across_max = w - width
            step_along = w
            step_across = 1
        a0 = int(math.floor(a - half_along))
        a0 = min(max(a0, 0), along_max)
        x0 = int(math.floor(c - half_across))
        x0 = min(max(x0, 0), across_max)
        out_int[k, I_ORIGIN] = a0
        out_int[k, I_ACROSS] = x0
        if along_rows:
            start = x0 * w + a0
        else:
            start = a0 * w + x0
        # background subtraction and binarisation while the window is read
        for j in range(length):
            n_dark = 0
            wsum = 0.0
            p = start + j * step_along
            for i in range(width):
                q = p + i * step_across
                entry = key_flat[q] + image_flat[q]
                n_dark += dark_table[entry]
                if i == 0:
                    wsum = weight_table[entry]
                else:
                    wsum = wsum + weight_table[entry]
            counts[j] = n_dark
            weights[j] = wsum
        # the component of maximum area: the run of lines with dark pixels of largest count
        first = -1
        end = 0
        best = -1
        n_runs = 0
        j = 0
        while j < length:
            if counts[j] == 0:
                j += 1
                continue
            run_first = j
            run_area = 0
            while j < length and counts[j] != 0:
                run_area += counts[j]
                j += 1
            n_runs += 1
            if run_area > best:
                best = run_area
                first = run_first
                end = j
        out_int[k, I_RUNS] = n_runs
        if n_runs == 0:
            continue
        area = 0
        moment = 0
        for j in range(first, end):
            area += counts[j]
            moment += counts[j] * j
        origin = a0 + 0.5                    # line j's centre is origin + j
        binary = origin + moment / area
        sub = binary
        ok = 1
        if subpixel:
            lo = first - margin if first > margin else 0
            hi = end + margin if end + margin < length else length
            total = 0.0
            for j in range(lo, hi):
                total += weights[j]
            if total > 0.25 * area:
                wmoment = 0.0
                for j in range(lo, hi):
                    wmoment += weights[j] * j
                sub = origin + wmoment / total
            else:
                ok = 0
        touches = (first == 0 and a0 > 0) or (end == length and a0 < along_max)
        out_int[k, I_FIRST] = first
        out_int[k, I_END] = end
        out_int[k, I_AREA] = area
        out_int[k, I_TOUCHES] = 1 if touches else 0
        out_int[k, I_SUBPIXEL_OK] = ok
        out_float[k, F_BINARY] = binary
        out_float[k, F_SUBPIXEL] = sub


_PAIRWISE_BLOCK = 128     # numpy's PW_BLOCKSIZE


@njit(cache=True, nogil=True)
def _pairwise_block(values: np.ndarray, lo: int, n: int, step: int) -> float:
    """numpy's pairwise sum of at most 128 doubles: ``values[lo + i // step]``, i < n, i
    stepping by ``step`` (1: float64 values; 2: the real parts of complex values, where
    numpy counts each element as two doubles and keeps four accumulators)."""
    if n < 8:
        res = 0.0
        for i in range(0, n, step):
            res += values[lo + i // step]
        return res
    i = 8
    if step == 1:
        r0, r1, r2, r3 = values[lo], values[lo + 1], values[lo + 2], values[lo + 3]
        r4, r5, r6, r7 = values[lo + 4], values[lo + 5], values[lo + 6], values[lo + 7]
        while i < n - (n % 8):
            e = lo + i
            r0 += values[e]
            r1 += values[e + 1]
            r2 += values[e + 2]
            r3 += values[e + 3]
            r4 += values[e + 4]
            r5 += values[e + 5]
            r6 += values[e + 6]
            r7 += values[e + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    else:
        r0, r2, r4, r6 = values[lo], values[lo + 1], values[lo + 2], values[lo + 3]
        while i < n - (n % 8):
            e = lo + i // 2
            r0 += values[e]
            r2 += values[e + 1]
            r4 += values[e + 2]
            r6 += values[e + 3]
            i += 8
        res = (r0 + r2) + (r4 + r6)
    while i < n:
        res += values[lo + i // step]
        i += step
    return res


@njit(cache=True, nogil=True)
def _pairwise(values: np.ndarray, lo: int, count: int, step: int, work_int: np.ndarray,
              work_float: np.ndarray) -> float:
    """numpy's pairwise sum of ``count`` values from ``values[lo]`` (see _pairwise_block):
    halves of n doubles, n2 = n / 2 rounded down to a multiple of 8, down to blocks of at
    most 128, each half summed before the two are added. Evaluated with an explicit stack
    (numba's cache cannot hold a recursive function); work_int (3, 64) and work_float (64,)
    hold the stack."""
    if count * step <= _PAIRWISE_BLOCK:
        return _pairwise_block(values, lo, count * step, step)
    n_lo = work_int[0]          # nodes to do: first double, number of doubles, expanded
    n_n = work_int[1]
    n_done = work_int[2]
    sums = work_float           # sums of finished nodes, left before right
    n_sums = 0
    n_lo[0] = 0
    n_n[0] = count * step
    n_done[0] = 0
    top = 1
    while top > 0:
        top -= 1
        first = n_lo[top]
        n = n_n[top]
        if n <= _PAIRWISE_BLOCK:
            sums[n_sums] = _pairwise_block(values, lo + first // step, n, step)
            n_sums += 1
        elif n_done[top] != 0:
            n_sums -= 1
            sums[n_sums - 1] = sums[n_sums - 1] + sums[n_sums]
        else:
            n2 = n // 2
            n2 -= n2 % 8
            n_done[top] = 1                    # add the halves once both are done
            top += 1
            n_lo[top] = first + n2             # the right half, done second
            n_n[top] = n - n2
            n_done[top] = 0
            top += 1
            n_lo[top] = first                  # the left half, done first
            n_n[top] = n2
            n_done[top] = 0
            top += 1
    return sums[0]


@njit(cache=True, nogil=True)
def scan_strips_kernel(key_flat: np.ndarray, image_flat: np.ndarray, weight_table: np.ndarray,
                       dark_table: np.ndarray, strips: np.ndarray, first_strip: int,
                       total_weight: float, run_limits: np.ndarray, dark_need: int,
                       field_width_px: int, out_segments: np.ndarray) -> tuple[int, int, float]:
    """The paper's segment test on search strips from ``first_strip`` on, until one has a segment.

    strips (n, 4) int64: col0, row0, width, length of each strip, in reading order;
    run_limits: (shortest, longest) plausible run of dark rows, px; dark_need: dark pixels
    that make a row dark. Adds each strip's mean coverage weight to ``total_weight`` in
    order, and writes the (col, row) middles of the first strip with segments to
    ``out_segments``. Returns (strips read so far, segments written, total_weight).
    """
    run_min = run_limits[0]
    run_max = run_limits[1]
    longest = 0
    widest = 0
    for k in range(strips.shape[0]):
        longest = max(longest, strips[k, 3])
        widest = max(widest, strips[k, 2])
    row_weight = np.empty(longest, dtype=np.float64)
    dark_row = np.empty(longest, dtype=np.bool_)
    cell = np.empty(widest, dtype=np.float64)
    work_int = np.empty((3, 64), dtype=np.int64)
    work_float = np.empty(64, dtype=np.float64)
    k = first_strip
    while k < strips.shape[0]:
        c0 = strips[k, 0]
        r0 = strips[k, 1]
        sw = strips[k, 2]
        length = strips[k, 3]
        for j in range(length):
            p = (r0 + j) * field_width_px + c0
            n_dark = 0
            if 2 * sw < 8:                   # numpy: fewer than 8 doubles, added in order
                weight = 0.0
                for i in range(sw):
                    entry = key_flat[p + i] + image_flat[p + i]
                    n_dark += dark_table[entry]
                    weight += weight_table[entry]
            else:                            # sw <= 20 (D <= 200 px): one pairwise block
                for i in range(sw):
                    entry = key_flat[p + i] + image_flat[p + i]
                    n_dark += dark_table[entry]
                    cell[i] = weight_table[entry]
                weight = _pairwise_block(cell, 0, 2 * sw, 2)
            row_weight[j] = weight
            dark_row[j] = n_dark >= dark_need
        total_weight += _pairwise(row_weight, 0, length, 1, work_int, work_float) / (sw * length)
        k += 1
        col = c0 + 0.5 * sw
        n_found = 0
        j = 0
        while j < length:
            if not dark_row[j]:
                j += 1
                continue
            a = j
            while j < length and dark_row[j]:
                j += 1
            n = j - a
            cut = a == 0 or j == length
            if n <= run_max and (n >= run_min or (cut and n >= 0.5 * run_min)):
                out_segments[n_found, 0] = col
                out_segments[n_found, 1] = r0 + 0.5 * (a + j)
                n_found += 1
        if n_found > 0:
            return k, n_found, total_weight
    return k, 0, total_weight


def warm_up() -> None:
    """Compile (or load from the cache) the kernel for the fields a process will pass.

    Fields from the bus are read-only views of the message (``np.frombuffer``), fields
    made in-process are writable: numba compiles one version for each. setup-env.sh calls
    this once after installing, and a tracker process at its start, so no field pays.
    """
    length = 8
    w = h = 8
    key = np.zeros(w * h, dtype=np.uint16)
    table_w = np.zeros(65536, dtype=np.float64)
    table_d = np.zeros(65536, dtype=np.uint8)
    requests = np.array([[4.0, 4.0, 1.0], [4.0, 4.0, 0.0]])
    geometry = np.array([w, h, length, 3, 1, 1], dtype=np.int64)
    out_int = np.zeros((2, N_INT), dtype=np.int64)
    out_float = np.zeros((2, N_FLOAT), dtype=np.float64)
    writable = np.zeros(w * h, dtype=np.uint8)
    read_only = np.frombuffer(bytes(w * h), dtype=np.uint8)
    strips = np.array([[0, 0, 2, 8]], dtype=np.int64)
    segments = np.zeros((8, 2), dtype=np.float64)
    for image in (writable, read_only):
        measure_bands_kernel(key, image, table_w, table_d, requests, geometry, out_int, out_float)
        scan_strips_kernel(key, image, table_w, table_d, strips, 0, 0.0,
                           np.array([1.0, 4.0]), 1, w, segments)


if __name__ == "__main__":
    warm_up()
