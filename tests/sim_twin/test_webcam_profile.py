"""The realistic twin's webcam profile (``RealismConfig.webcam()``): each effect does to a frame what it does on a
USB webcam streaming MJPG, and on the webcam twin the cube and the tag are still found where the truth says."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calibration.tags import TagDetector
from calibration.target import TargetDetector
from sim_twin import TAG_ID, TwinConfig, UArmTwin
from sim_twin.realism import CameraRealism, RealismConfig

K = np.array([[500.0, 0.0, 79.5], [0.0, 500.0, 59.5], [0.0, 0.0, 1.0]])


def _camera(**effects) -> CameraRealism:
    quiet = dict(k1=(0.0, 0.0), k2=(0.0, 0.0), noise_sigma=0.0, exposure_jitter=0.0, white_balance_jitter=0.0)
    return CameraRealism(RealismConfig(**(quiet | effects)), np.random.default_rng(0), K, np.random.default_rng(1))


def _grey(level: float, size=(120, 160)) -> np.ndarray:
    return np.full((*size, 3), level, np.uint8)


def test_the_basic_profile_has_no_webcam_effect_and_the_webcam_profile_all() -> None:
    assert not RealismConfig().webcam_effects
    webcam = RealismConfig.webcam()
    assert webcam.webcam_effects and webcam.demosaic and webcam.jpeg_quality == 75 and webcam.drop_rate > 0
    with pytest.raises(ValueError, match="jpeg_quality"):
        RealismConfig(jpeg_quality=101)


def test_vignetting_darkens_the_corners() -> None:
    out = _camera(vignetting=0.3).process(_grey(200), K).astype(float)
    assert out[0, 0].mean() == pytest.approx(200 * 0.7, abs=3) and out[60, 80].mean() == pytest.approx(200, abs=2)


def test_noise_grows_with_the_signal() -> None:
    camera = _camera(shot_noise_gain=0.8, noise_sigma=1.0)
    dark, bright = camera.process(_grey(30), K).std(), camera.process(_grey(200), K).std()
    assert bright > 2.0 * dark and bright == pytest.approx(np.sqrt(1 + 0.8 * 200), rel=0.15)


def test_mains_flicker_makes_rolling_shutter_bands() -> None:
    out = _camera(flicker_amplitude=0.05, readout_s=0.03).process(_grey(150), K, time_s=0.0)
    rows = out.mean(axis=(1, 2))
    assert rows.max() - rows.min() == pytest.approx(2 * 0.05 * 150, rel=0.2)  # three bands over 30 ms at 100 Hz
    crossings = np.count_nonzero(np.diff(np.sign(rows - rows.mean())))
    assert 4 <= crossings <= 8


def test_auto_exposure_brings_a_bright_scene_to_its_target() -> None:
    camera = _camera(auto_exposure_target=0.4, auto_exposure_rate=0.3)
    means = [camera.process(_grey(230), K).mean() for _ in range(15)]
    assert means[0] > 180 and means[-1] == pytest.approx(0.4 * 255, rel=0.05)


def test_demosaicing_keeps_colours_and_softens_edges() -> None:
    scene = _grey(40)
    scene[:, 80:] = (200, 30, 25)  # a red half
    out = _camera(demosaic=True).process(scene, K)
    assert tuple(out[60, 120]) == pytest.approx((200, 30, 25), abs=3) and tuple(out[60, 20]) == pytest.approx(
        (40, 40, 40), abs=3)
    assert np.abs(out[:, 79:81].astype(int) - scene[:, 79:81]).max() > 10  # interpolated across the edge


def test_mjpg_frames_are_jpeg_decodes() -> None:
    rng = np.random.default_rng(0)
    scene = np.clip(rng.normal(128, 30, (120, 160, 3)), 0, 255).astype(np.uint8)
    out = _camera(jpeg_quality=60).process(scene, K)
    again = cv2.imdecode(cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 60])[1], cv2.IMREAD_COLOR)
    # A JPEG decode re-encodes almost unchanged; the raw noisy frame does not (it loses its fine noise).
    assert np.abs(again[..., ::-1].astype(int) - out).mean() < 0.5 * np.abs(out.astype(int) - scene).mean()


def test_a_webcam_drops_about_its_rate_of_frames() -> None:
    camera = _camera(drop_rate=0.05)
    assert 30 <= sum(camera.drops_frame() for _ in range(1000)) <= 75
    assert not any(_camera().drops_frame() for _ in range(100))


def test_the_webcam_twin_shows_the_cube_and_the_tag_where_the_truth_says() -> None:
    # The auto-exposure in one step (it settles over a few frames otherwise): one frame to meter, one to use.
    twin = UArmTwin(TwinConfig(fast_render=True, realism=RealismConfig.webcam(auto_exposure_rate=1.0)), seed=0)
    twin.move_to((200.0, 60.0, 80.0))
    twin.run_for(0.5)
    twin.render("top")
    frame = twin.render("top")
    cube = TargetDetector().detect(frame)
    assert cube.found, cube.reason
    assert np.linalg.norm(cube.centroid_px - twin.project_mm("top", twin.cube_position_mm())) < 1.5
    tag = TagDetector(upsample=2).detect_id(frame, TAG_ID)
    assert tag is not None and np.linalg.norm(tag.center_px - twin.project_mm("top", twin.tag_center_mm())) < 1.5
    assert (frame.max(axis=2) >= 250).mean() < 0.05  # not a saturated frame: the auto-exposure holds it down
    twin.close()
