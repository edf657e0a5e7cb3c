"""Tracker bench: time per field (predicted, search), pixels read, accuracy against the truth."""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from swingstrike.sim.camera import Camera, CameraConfig
from swingstrike.vision.config import TrackerConfig
from swingstrike.vision.draw import annotate, draw_circle, draw_cross, upscale
from swingstrike.vision.results import FieldResult
from swingstrike.tools.bench.synthetic import Orbit, centres_at, default_orbits, fields
from swingstrike.vision.tracker import Tracker

# A swing of 0.45 m: 0.95 m/s at the bottom, and ball 1 leaves the field at its far end.
BENCH_AMPLITUDE_M = 0.45
PREDICTION_NOISE_PX = 0.3        # estimator's error one field ahead (paper: <= 0.5 px)


def _stats_us(samples_ns: list[int]) -> dict[str, float]:
    us = np.asarray(samples_ns, dtype=np.float64) * 1e-3
    return {"median": round(float(np.median(us)), 1), "p99": round(float(np.percentile(us, 99)), 1),
            "n": int(us.size)}


def _truth_predictor(truth: dict[float, np.ndarray], rng: np.random.Generator,
                     sigma_px: float) -> Callable[[int, float], tuple[float, float] | None]:
    """A stand-in for the estimator: the projected truth plus Gaussian error of ``sigma_px``."""
    errors = {t: rng.normal(0.0, sigma_px, size=c.shape) for t, c in truth.items()}

    def predict(i: int, t_s: float) -> tuple[float, float] | None:
        c = truth[t_s][i] + errors[t_s][i]
        return float(c[0]), float(c[1])

    return predict


def _render(camera: Camera, orbits: tuple[Orbit, ...], n_fields: int,
            seed: int) -> list[tuple[float, np.ndarray, np.ndarray]]:
    return list(fields(camera, orbits, n_fields, np.random.default_rng(seed)))


def _timed(tracker: Tracker, frames: list[tuple[float, np.ndarray, np.ndarray]],
           predict: Callable[[int, float], tuple[float, float] | None] | None,
           reset_each: bool) -> tuple[list[int], list[FieldResult]]:
    clock = time.perf_counter_ns
    samples: list[int] = []
    results: list[FieldResult] = []
    tracker.reset()
    for t, image, _ in frames:
        if reset_each:
            tracker.reset()
        t0 = clock()
        res = tracker.process(image, t, predict)
        samples.append(clock() - t0)
        results.append(res)
    return samples, results


def _accuracy(results: list[FieldResult],
              frames: list[tuple[float, np.ndarray, np.ndarray]]) -> dict[str, float]:
    sub, binary = [], []
    in_view = found = 0
    for res, (_, image, truth) in zip(results, frames):
        h, w = image.shape
        for ball in res.balls:
            c = truth[ball.index]
            if 10 <= c[0] <= w - 10 and 10 <= c[1] <= h - 10:
                in_view += 1
                found += ball.usable
            if ball.usable:
                sub.append(np.subtract(ball.centre_px, c))
                binary.append(np.subtract(ball.centre_binary_px, c))
    s, b = np.array(sub), np.array(binary)
    return {"rms_px": round(float(np.sqrt((s ** 2).sum(axis=1).mean())), 4),
            "rms_binary_px": round(float(np.sqrt((b ** 2).sum(axis=1).mean())), 4),
            "max_px": round(float(np.abs(s).max()), 4),
            "usable": int(len(s)), "usable_fraction_in_view": round(found / max(in_view, 1), 4)}


def _numpy_floor_us() -> float:
    """Median time of one small numpy call here (np.add on 96 int16): the machine's unit of cost."""
    a = np.zeros(96, dtype=np.int16)
    clock = time.perf_counter_ns
    samples = []
    for _ in range(2000):
        t0 = clock()
        np.add(a, a)
        samples.append(clock() - t0)
    return round(float(np.median(samples)) * 1e-3, 2)


def bench_tracker(n_fields: int = 250, seed: int = 0,
                  noise_levels: tuple[float, ...] = (0.0, 1.0, 2.0, 4.0, 8.0)) -> dict:
    """Speed, pixels read and accuracy of the tracker on 350 x 270 fields of two swinging balls.

    Balls on ellipses up to 0.45 m (0.95 m/s) with the default camera (noise sigma 2,
    4 ms exposure blur, 0.1 ms stamp jitter). Timings are in-process around
    ``Tracker.process`` (us per field, both balls): with an external prediction (the
    truth plus 0.3 px noise, standing in for the estimator), with the tracker's own
    predictor, and the full search (history reset before every field). Accuracy:
    RMS of |centre - projected truth| over the usable measurements, coverage-weighted
    (ours) and binary (the paper's), per camera noise level.
    """
    orbits = default_orbits(BENCH_AMPLITUDE_M)
    camera = Camera(CameraConfig(), seed=seed)
    frames = _render(camera, orbits, n_fields, seed)
    truth = {t: c for t, _, c in frames}
    predict = _truth_predictor(truth, np.random.default_rng(seed + 1), PREDICTION_NOISE_PX)
    tracker = Tracker(TrackerConfig())
    tracker.set_background(camera.background())
    _timed(tracker, frames[:20], predict, False)                  # warm up
    pred_ns, pred_res = _timed(tracker, frames, predict, False)
    own_ns, own_res = _timed(tracker, frames, None, False)
    search_ns, search_res = _timed(tracker, frames, None, True)
    rng_empty = np.random.default_rng(seed + 4)
    empty = [(t, camera.render(np.zeros((0, 3)), rng_empty), c) for t, _, c in frames[:100]]
    empty_ns, _ = _timed(tracker, empty, None, True)          # every strip read, nothing found
    paper = Tracker(TrackerConfig.paper())
    paper.set_background(camera.background())
    paper_ns, paper_res = _timed(paper, frames, predict, False)

    def pixels(results: list[FieldResult], mode: str) -> int:
        counts = [r.pixels_read for r in results if all(b.mode == mode for b in r.balls)]
        return int(np.median(counts)) if counts else 0

    # the camera's render, compiled compositing and its numpy reference in turn, field by
    # field (the same fields, so the two medians compare on one machine state)
    reference = Camera(CameraConfig(), seed=seed, compiled=False)
    render_ns: list[int] = []
    reference_ns: list[int] = []
    rng = np.random.default_rng(seed)
    for k in range(200):
        t = k * camera.field_period_s
        times = camera.exposure_times(t, rng)
        centres = np.stack([centres_at(orbits, s) for s in times])
        for cam, out in ((camera, render_ns), (reference, reference_ns)):
            t0 = time.perf_counter_ns()
            cam.render(centres, rng)
            out.append(time.perf_counter_ns() - t0)

    accuracy = {}
    for sigma in noise_levels:
        cam = Camera(replace(CameraConfig(), noise_sigma_grey=sigma), seed=seed)
        fr = _render(cam, orbits, n_fields, seed + 2)
        tr = Tracker(TrackerConfig())
        tr.set_background(cam.background())
        pr = _truth_predictor({t: c for t, _, c in fr}, np.random.default_rng(seed + 3),
                              PREDICTION_NOISE_PX)
        _, res = _timed(tr, fr, pr, False)
        accuracy[f"sigma_{sigma:g}"] = _accuracy(res, fr)

    modes = {m: sum(b.mode == m for r in pred_res for b in r.balls)
             for m in ("predicted", "search", "lost", "out_of_view")}
    return {
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "opencv": cv2.__version__, "numpy_call_floor_us": _numpy_floor_us()},
        "scene": {"field_px": [camera.width_px, camera.height_px], "n_fields": n_fields,
                  "ball_diameter_px": round(camera.image_diameter_px(orbits[0].rest_m), 2),
                  "max_speed_m_s": round(max(o.max_speed_m_s() for o in orbits), 2),
                  "modes_with_prediction": modes},
        # the budget figure (<= 50 us): Tracker.process per field, both balls in
        # their predicted windows placed by an external (estimator-like) prediction
        "compute_per_field_with_prediction_us": {
            "p50": _stats_us(pred_ns)["median"], "p99": _stats_us(pred_ns)["p99"]},
        "us_per_field": {"predicted_external": _stats_us(pred_ns),
                         "predicted_own": _stats_us(own_ns),
                         "predicted_paper_exact": _stats_us(paper_ns),
                         "full_search": _stats_us(search_ns),
                         "full_search_nothing_found": _stats_us(empty_ns)},
        "pixels_read_per_field": {"predicted": pixels(pred_res, "predicted"),
                                  "full_search": pixels(search_res, "search"),
                                  "full_search_nothing_found": sum(
                                      w.width * w.height for w in tracker.strips),
                                  "field": camera.width_px * camera.height_px},
        "accuracy_vs_truth": accuracy,
        "accuracy_paper_exact_sigma_2": _accuracy(paper_res, frames),
        "accuracy_own_predictor_sigma_2": _accuracy(own_res, frames),
        "camera_render_us": _stats_us(render_ns),
        "camera_render_numpy_reference_us": _stats_us(reference_ns),
    }


# ---- pictures ---------------------------------------------------------------------------

def camera_field_image(seed: int = 0, scale: int = 2) -> np.ndarray:
    """A rendered field (balls moving, strings drawn) with the projected truth, x``scale``."""
    camera = Camera(CameraConfig(), seed=seed)
    orbits = default_orbits(0.30)
    t = 0.9
    rng = np.random.default_rng(seed)
    pivots = np.array([o.pivot_m for o in orbits])
    image = camera.capture(t, lambda s: centres_at(orbits, s), rng, pivots)
    canvas = upscale(image, scale)
    centres = centres_at(orbits, t)
    for c, p in zip(camera.project(centres), centres):
        draw_circle(canvas, (float(c[0]), float(c[1])), 0.5 * camera.image_diameter_px(p), scale,
                    (0, 255, 0))
        draw_cross(canvas, (float(c[0]), float(c[1])), scale, (0, 0, 255), 3.0)
    cv2.putText(canvas, "sim camera 350x270, sigma 2, 4 ms blur; green: projected truth",
                (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 160), 1, cv2.LINE_AA)
    return canvas


def tracker_field_image(seed: int = 0, scale: int = 2) -> np.ndarray:
    """One field where ball 0 is followed in its predicted windows and ball 1's prediction
    misses, so the search strips and square windows find it again; x``scale``."""
    camera = Camera(CameraConfig(), seed=seed)
    orbits = default_orbits(0.30)
    frames = _render(camera, orbits, 12, seed)
    tracker = Tracker(TrackerConfig())
    tracker.set_background(camera.background())
    for t, image, _ in frames[:-1]:
        tracker.process(image, t)
    t, image, truth = frames[-1]

    def predict(i: int, t_s: float) -> tuple[float, float] | None:
        c = truth[i]
        if i == 0:
            return float(c[0]) + 0.4, float(c[1]) - 0.3
        return float(c[0]) - 30.0, float(c[1]) + 25.0

    result = tracker.process(image, t, predict)
    canvas = annotate(image, result, truth, camera.image_diameter_px(orbits[0].rest_m), scale)
    cv2.putText(canvas, f"strips orange, 32x32 blue, 32x3 green, 3x32 magenta; "
                f"{result.pixels_read} px read", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.42,
                (0, 0, 160), 1, cv2.LINE_AA)
    return canvas


def write_images(directory: Path, seed: int = 0) -> list[Path]:
    """Write camera_field.png and tracker_field.png into ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for name, image in (("camera_field.png", camera_field_image(seed)),
                        ("tracker_field.png", tracker_field_image(seed))):
        path = directory / name
        if not cv2.imwrite(str(path), image):
            raise OSError(f"could not write {path}")
        out.append(path)
    return out


def _print_table(figures: dict) -> None:
    us = figures["us_per_field"]
    print("tracker, 350 x 270 fields, two balls "
          f"(numpy call floor here {figures['machine']['numpy_call_floor_us']} us)")
    for name, s in us.items():
        print(f"  {name:<26} median {s['median']:>8.1f} us   p99 {s['p99']:>8.1f} us")
    px = figures["pixels_read_per_field"]
    c = figures["compute_per_field_with_prediction_us"]
    print(f"  tracker compute per field with prediction: p50 {c['p50']:.1f} us, "
          f"p99 {c['p99']:.1f} us")
    print(f"  pixels read: predicted {px['predicted']}, full search {px['full_search']} "
          f"(field {px['field']})")
    print("  accuracy vs projected truth (usable measurements, |error| RMS px):")
    for name, a in figures["accuracy_vs_truth"].items():
        print(f"    {name:<10} coverage-weighted {a['rms_px']:.3f}   "
              f"binary {a['rms_binary_px']:.3f}"
              f"   usable {a['usable']} ({100 * a['usable_fraction_in_view']:.1f}% of in-view)")
    a = figures["accuracy_paper_exact_sigma_2"]
    print(f"    paper-exact config, sigma 2: {a['rms_px']:.3f} px")
    r = figures["camera_render_us"]
    print(f"  camera render: median {r['median']:.0f} us, p99 {r['p99']:.0f} us per field")


def main(argv: list[str] | None = None) -> None:
    """``python -m swingstrike.tools.bench.vision [--fields N] [--json] [--images DIR]``.

    Prints :func:`bench_tracker`'s figures (a table, or JSON); ``--images DIR`` also
    writes camera_field.png and tracker_field.png there.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fields", type=int, default=250, help="fields per run (default 250)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--images", type=Path, default=None,
                        help="also write camera_field.png and tracker_field.png here")
    args = parser.parse_args(argv)
    figures = bench_tracker(args.fields, args.seed)
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        _print_table(figures)
    if args.images is not None:
        for path in write_images(args.images, args.seed):
            print(f"wrote {path}")


if __name__ == "__main__":
    main()
