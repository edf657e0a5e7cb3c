"""The vision loop live: sim camera -> grabber -> tracker <-> estimator, real processes.

The test is evaluation: it compares what the pipeline saw with the simulator's truth,
read back from the run's MCAP.
"""

from __future__ import annotations

import re

from pathlib import Path

import cv2
import numpy as np
import pytest

from swingstrike.logs.frames import iter_restored
from swingstrike.logs.merged import scan_log
from swingstrike.msgs import BallObservations, Frame, MotionEstimate, SimTruth
from swingstrike.sim.stand_file import camera_config
from swingstrike.sim.camera import Camera
from swingstrike.sim.config import load_stand_config
from swingstrike.sim.trial import draw_trial
from swingstrike.sim.world import World

from conftest import REPO, launch_file, read_log

pytestmark = pytest.mark.integration




def test_tracker_follows_the_simulated_balls_with_estimator_windows(tmp_path: Path,
                                                                    stand_factory) -> None:
    launch, _ = launch_file(tmp_path, template=REPO / "launch.toml",
                            replace={'operation = "free"': 'operation = "calibration"'})
    # 16 s: the five processes take ~8 s to start on a loaded 2-core machine (imports, the
    # compiled kernels), and the checks below need ~8 s of tracked fields
    stand = stand_factory(launch, duration=16, args=("--only", "recorder", "sim_stand", "grabber",
                                                     "tracker", "estimator", "scene"))
    assert stand.wait(120) == 0, stand.output
    log = read_log(tmp_path / "logs")
    obs = [BallObservations.FromString(m.data) for m in log["ss/tracker/observations"]]
    motion = [MotionEstimate.FromString(m.data) for m in log["ss/estimator/motion"]]
    truth = [SimTruth.FromString(m.data) for m in log["ss/sim/truth"]]
    assert len(obs) > 100 and len(motion) > 60
    # windows placed from the estimator's models: predicted mode with a prediction
    late = obs[len(obs) // 2:]
    predicted = [b for o in late for b in o.balls if b.mode == 2 and b.has_prediction]
    assert len(predicted) > 0.9 * 2 * len(late)
    assert {m.kind for e in motion for m in e.models} <= {1, 2}
    # centres against the projected truth (truth at 100 Hz: interpolate to exposure)
    cam = Camera(camera_config(None))
    t_truth = np.array([t.t_ns for t in truth]) * 1e-9
    errors = []
    for o in late:
        t = o.exposure_ns * 1e-9
        k = np.searchsorted(t_truth, t)
        if not 0 < k < len(truth):
            continue
        w = (t - t_truth[k - 1]) / (t_truth[k] - t_truth[k - 1])
        for b in o.balls:
            if not b.found:
                continue
            p0, p1 = truth[k - 1].balls[b.ball].position, truth[k].balls[b.ball].position
            p = np.array([[p0.x + w * (p1.x - p0.x), p0.y + w * (p1.y - p0.y),
                           p0.z + w * (p1.z - p0.z)]])
            col, row = cam.project(p)[0]
            errors.append(np.hypot(b.centre_px.col - col, b.centre_px.row - row))
    errors = np.array(errors)
    # the stand in 3D for Foxglove: both balls, strings, predictions, and the arm's transforms
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    scene = SceneUpdate.FromString(log["ss/scene"][-1].data)
    assert len(scene.entities[0].spheres) == 2 and len(scene.entities[0].lines) >= 4
    tf = FrameTransforms.FromString(log["ss/scene/tf"][-1].data)
    assert {t.child_frame_id for t in tf.transforms} >= {"arm_base", "link6", "racket"}
    assert len(errors) > 100
    assert np.sqrt(np.mean(errors ** 2)) < 0.5, f"RMS {np.sqrt(np.mean(errors ** 2)):.3f} px"


def _grabber_after_tracker(text: str, source: str) -> str:
    """The launch file with the grabber reading ``source`` (its params' source keys) and
    started after the tracker is up: a video or a log plays from its first field once the
    grabber is up, so no field goes out before the tracker listens."""
    text = text.replace('params = { camera = "cam0", source = "sim", background_frames = 8 }',
                        f'params = {{ camera = "cam0", {source}, background_frames = 8 }}')
    grabber = re.search(r"\[process\.grabber\]\n(?:(?!\[).*\n)*", text)
    assert grabber is not None
    text = text.replace(grabber.group(0), "")
    text = text.replace('[process.tracker]\n', '[process.tracker]\nwait_ready = true\n')
    return text + "\n" + grabber.group(0)


def test_tracker_reads_a_video_file_through_the_opencv_source(tmp_path: Path,
                                                              stand_factory) -> None:
    """A video made from the simulator with cv2.VideoWriter, played by the grabber."""
    cfg = load_stand_config()
    cam = Camera(camera_config(None), seed=3)
    world = World(cfg, seed=3)
    world.reset(draw_trial(cfg, "calibration", np.random.default_rng(3)))
    video = tmp_path / "swing.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"FFV1"), 25,
                             (cam.width_px, cam.height_px), True)
    rng = np.random.default_rng(0)
    for i in range(100):
        if i < 8:
            img = cam.render(np.zeros((1, 0, 3)), rng)      # background before the balls
        else:
            img = cam.render(world.ball_positions(), rng)
            world.advance_to(world.t_s + 0.04)
        writer.write(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    writer.release()
    launch, _ = launch_file(tmp_path, template=REPO / "launch.toml")
    launch.write_text(_grabber_after_tracker(
        launch.read_text(), f'source = "opencv", device = "{video}", rate_hz = 25'))
    # 4 s of video after a startup of up to ~8 s (the tracker waits for its numba kernels)
    stand = stand_factory(launch, duration=16, args=("--only", "recorder", "grabber", "tracker"))
    assert stand.wait(90) == 0, stand.output
    assert "video" in stand.output and "ended" in stand.output
    log = read_log(tmp_path / "logs")
    obs = [BallObservations.FromString(m.data) for m in log["ss/tracker/observations"]]
    both = [o for o in obs if sum(b.found for b in o.balls) == 2]
    assert len(both) > 60, f"{len(both)} of {len(obs)} fields with both balls"


def test_the_tracker_runs_on_the_fields_of_a_recorded_log(tmp_path: Path,
                                                         stand_factory) -> None:
    """grabber source = "log": the fields of an earlier run, pixels and pace as recorded."""
    first_dir, again_dir = tmp_path / "first", tmp_path / "again"
    first_dir.mkdir()
    again_dir.mkdir()
    launch, _ = launch_file(first_dir, template=REPO / "launch.toml")
    stand = stand_factory(launch, duration=4, args=(
        "--only", "recorder", "sim_stand", "grabber",
        "--set", 'sim_stand.operation="calibration"'))
    assert stand.wait(90) == 0, stand.output
    (tmp_path / "logs").rename(first_dir / "logs")           # the next run logs afresh
    (recorded,) = sorted((first_dir / "logs").glob("*.mcap"))
    scan = scan_log(recorded)
    restored = [Frame.FromString(m.data) for _, m in iter_restored(
        scan, [cid for cid, ch in scan.channels.items() if ch.topic == "ss/camera/cam0/frames"])]
    assert len(restored) > 80 and all(f.data for f in restored)

    launch, _ = launch_file(again_dir, template=REPO / "launch.toml")
    launch.write_text(_grabber_after_tracker(launch.read_text(),
                                             f'source = "log", log = "{recorded}"'))
    played_s = (restored[-1].header.exposure_ns - restored[0].header.exposure_ns) * 1e-9
    stand = stand_factory(launch, duration=played_s + 3.0,
                          args=("--only", "recorder", "grabber", "tracker"))
    assert stand.wait(120) == 0, stand.output
    assert "log ended after" in stand.output
    log = read_log(tmp_path / "logs")
    again = [Frame.FromString(m.data) for m in log["ss/camera/cam0/frames"]]
    # every recorded field again, in order (header-only in the new log: compare sizes and
    # times), re-stamped at the recorded intervals on today's clock
    assert len(again) == len(restored)
    gaps = np.diff([f.header.exposure_ns for f in again])
    want = np.diff([f.header.exposure_ns for f in restored])
    np.testing.assert_allclose(gaps, want, atol=1e3)       # ns
    assert again[0].header.exposure_ns > restored[-1].header.exposure_ns
    obs = [BallObservations.FromString(m.data) for m in log["ss/tracker/observations"]]
    both = [o for o in obs if sum(b.found for b in o.balls) == 2]
    assert len(both) > 0.7 * len(restored), f"{len(both)} of {len(obs)} fields with both balls"
