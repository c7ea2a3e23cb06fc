"""The realistic twin: distorted frames that match its ground-truth lens, latency, arm report error."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.tags import TagDetector
from sim_twin import TAG_ID, TwinConfig, UArmTwin
from sim_twin.realism import RealismConfig, move_duration_s


@pytest.fixture(scope="module")
def twin():
    return UArmTwin(TwinConfig(fast_render=True, realism=RealismConfig()), seed=3)


def test_tag_appears_where_the_distorted_ground_truth_says(twin) -> None:
    twin.move_to((170.0, 150.0, 40.0))
    twin.run_for(0.5)  # past the camera latency
    detection = TagDetector(upsample=2).detect_id(twin.render("top"), TAG_ID)
    assert detection is not None
    truth = np.array(twin.project_mm("top", twin.tag_center_mm()))
    assert np.linalg.norm(detection.center_px - truth) < 1.0
    lens = twin.camera_lens("top")
    pinhole = lens.undistort_pixels(truth[None])[0]
    assert np.linalg.norm(pinhole - truth) > 1.0  # the lens really bends the image there


def test_frames_lag_the_arm_by_the_camera_latency(twin) -> None:
    detector = TagDetector(upsample=2)
    twin.move_to((220.0, -80.0, 80.0))
    twin.run_for(0.5)
    twin.begin_move((220.0, 80.0, 80.0), 200.0)
    history = []
    for _ in range(40):  # 0.4 s into the move, the arm at full speed
        twin.run_for(0.01)
        history.append((twin.time_s, twin.tag_center_mm()))
    detection = detector.detect_id(twin.render("top"), TAG_ID)
    assert detection is not None
    latency = twin.camera_latency_s("top")
    assert 0.05 <= latency <= 0.13
    now = np.array(twin.project_mm("top", history[-1][1]))
    then = np.array(twin.project_mm("top", min(history, key=lambda h: abs(h[0] - (twin.time_s - latency)))[1]))
    assert np.linalg.norm(now - then) > 10.0  # the arm moved visibly during the latency
    assert np.linalg.norm(detection.center_px - then) < 0.3 * np.linalg.norm(detection.center_px - now)


def test_reported_position_differs_from_the_truth_by_millimetres(twin) -> None:
    errors = []
    for target in ((220.0, 40.0, 60.0), (200.0, -40.0, 90.0), (250.0, 0.0, 40.0)):
        twin.move_to(target)
        errors.append(twin.position_mm() - twin.true_position_mm())
        np.testing.assert_allclose(errors[-1], twin.arm_error_mm())
    norms = np.linalg.norm(errors, axis=1)
    assert 0.2 < norms.mean() < 6.0 and np.ptp(norms) > 0.0  # a bias plus noise that changes per move
    ideal = UArmTwin(TwinConfig(fast_render=True), seed=3)
    np.testing.assert_array_equal(ideal.arm_error_mm(), np.zeros(3))
    assert ideal.camera_lens("top") is None


def test_moves_take_longer_with_the_firmware_acceleration() -> None:
    assert move_duration_s(100.0, 100.0, 800.0) == pytest.approx(1.125)
    assert move_duration_s(5.0, 100.0, 800.0) == pytest.approx(2 * np.sqrt(5.0 / 800.0))
    assert move_duration_s(0.0, 100.0, 800.0) == 0.0
    with pytest.raises(ValueError, match="latency_s"):
        RealismConfig(latency_s=(0.2, 0.1))
