"""The stand description: one loader, clear errors, and its values written nowhere else."""

from __future__ import annotations

import ast
import tomllib
from dataclasses import replace
from pathlib import Path

import pytest

from conftest import REPO
from swingstrike.camera_model import CameraGeometry
from swingstrike.planning.geometry import StandGeometry
from swingstrike.resources import default_stand
from swingstrike.sim.camera import CameraConfig
from swingstrike.sim.config import load_stand_config
from swingstrike.stand import StandError, load_stand, packaged_stand


def _edited(tmp_path: Path, old: str, new: str) -> Path:
    text = default_stand().read_text()
    assert old in text
    path = tmp_path / "stand.toml"
    path.write_text(text.replace(old, new, 1))
    return path


def test_the_packaged_stand_is_the_paper_stand_and_every_reader_sees_the_same_one() -> None:
    stand = packaged_stand()
    assert (stand.camera.width_px, stand.camera.height_px) == (350, 270)
    assert stand.camera.focal_length_px == pytest.approx(11.2 / 0.017)
    assert stand.tape_distance_m == pytest.approx(0.50)
    assert stand.rest_depth_m == pytest.approx(2.20)
    # the simulator's configuration carries this very description
    assert load_stand_config().description == stand
    # the simulated camera's mounting is the mount's, by default and when built from it
    assert CameraConfig().mount() == stand.camera
    assert CameraConfig.of(stand.camera, exposure_s=0.01).mount() == stand.camera
    # the planner's geometry and the estimator's camera geometry
    geo = StandGeometry.default()
    assert [b.rest_m for b in geo.balls] == [b.rest_position_m for b in stand.balls]
    assert geo.targets_m == stand.target.positions_m
    assert CameraGeometry.packaged().pixel_pitch_mm == stand.camera.pixel_pitch_mm


def test_a_changed_mount_reaches_the_camera_model(tmp_path: Path) -> None:
    stand = load_stand(_edited(tmp_path, "pixel_pitch_mm = 0.017", "pixel_pitch_mm = 0.0085"))
    geom = CameraGeometry.of(stand.camera, width_px=700, height_px=540)
    assert geom.image_plane_mm(350.0 + 10.0, 270.0) == pytest.approx((0.085, 0.0))
    assert geom.pixel_of_image_plane(*geom.image_plane_mm(12.25, 400.5)) == \
        pytest.approx((12.25, 400.5))


@pytest.mark.parametrize(("old", "new", "says"), [
    ("tool_offset_m = 0.15", "tool_offset = 0.15", "[racket]: unknown key(s) tool_offset"),
    ("yaw_rad = 0.8727\n", "", "[arm.base]: missing key(s) yaw_rad"),
    ("width_px = 350", "width_px = 3.5", "CameraMount.width_px must be an integer >= 8"),
    ("pixel_pitch_mm = 0.017", "pixel_pitch_mm = -0.017", "pixel_pitch_mm must be a finite"),
    ("focal_length_mm = 11.2", 'focal_length_mm = "long"', "focal_length_mm: must be a number"),
    ("target_position_m = [-0.25, 0.45, 0.20]", "target_position_m = [-0.25, 0.45, 0.90]",
     "z must lie on its axis"),
    ("rest_position_m = [0.25, 0.0, 0.20]", "rest_position_m = [-0.24, 0.0, 0.20]",
     "rest positions overlap"),
])
def test_a_bad_stand_file_is_refused_with_what_and_where(tmp_path: Path, old: str, new: str,
                                                          says: str) -> None:
    path = _edited(tmp_path, old, new)
    with pytest.raises(StandError) as err:
        load_stand(path)
    assert says in str(err.value) and str(path) in str(err.value)
    with pytest.raises(StandError):         # the simulator reads it through the same loader
        load_stand_config(path)


def test_a_missing_or_broken_file_says_so(tmp_path: Path) -> None:
    with pytest.raises(StandError, match="not found"):
        load_stand(tmp_path / "nope.toml")
    (tmp_path / "bad.toml").write_text("[camera\n")
    with pytest.raises(StandError, match="not valid TOML"):
        load_stand(tmp_path / "bad.toml")


def test_the_simulated_camera_takes_its_mounting_only_from_the_mount() -> None:
    with pytest.raises(ValueError, match="pixel_pitch_mm belong to the camera mount"):
        CameraConfig.of(packaged_stand().camera, pixel_pitch_mm=0.01)
    moved = replace(packaged_stand().camera, yaw_rad=0.0)
    assert CameraConfig.of(moved).yaw_rad == 0.0


def _measured_values() -> set[float]:
    """The stand.toml numbers that only a stand can know (the camera mount, the arm base,
    the racket, the ball size): distinctive enough that a literal equal to one is a copy."""
    raw = tomllib.loads(default_stand().read_text())
    cam = raw["camera"]
    values = {cam["pixel_pitch_mm"], cam["focal_length_mm"], cam["yaw_rad"],
              raw["racket"]["normal_tilt_rad"],
              raw["arm"]["base"]["position_m"][1], raw["arm"]["base"]["yaw_rad"],
              raw["arm"]["base"]["mount_to_shoulder_m"], raw["ball1"]["diameter_m"],
              raw["ball1"]["diameter_m"] / 2}
    return {abs(float(v)) for v in values}


def test_no_module_writes_a_measured_value_of_the_stand_as_a_literal() -> None:
    values = _measured_values()
    found = []
    for root in ("swingstrike", "procs", "tools"):
        for path in sorted((REPO / root).rglob("*.py")):
            if "msgs" in path.parts:
                continue
            for node in ast.walk(ast.parse(path.read_text())):
                if (isinstance(node, ast.Constant) and isinstance(node.value, float)
                        and abs(node.value) in values):
                    found.append(f"{path.relative_to(REPO)}:{node.lineno} {node.value}")
    assert found == []
