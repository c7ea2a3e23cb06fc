"""The target detector refuses what it cannot be sure of, on the twin's top camera (its true map): a red mug of
1.3 times the cube's area beside the cube, a cube cut by the image edge, and an arm link over part of the cube
with the tool 80 mm away each give "no target" with the reason, never a wrong cube (the issue's three scenes)."""

import cv2
import numpy as np
import pytest

import sim_twin
from calibration.camera_model import ProjectiveCameraModel
from calibration.reward import ReachReward
from calibration.target import TargetDetector, TargetLocator
from calibration.tracking import ARM_COVERING, TargetTracker
from uarm.arm_links import arm_link_points_mm

AWAY_MM = (150.0, -200.0, 160.0)  # the arm out of the top camera's view of the cube
OVER_PART_OF_CUBE_MM = (310.0, 20.0, 50.0)  # the tool 82 mm from the cube, its wrist over half of it


@pytest.fixture(scope="module")
def twin():
    arm = sim_twin.UArmTwin(sim_twin.TwinConfig(fast_render=True), seed=0)
    yield arm
    arm.close()


@pytest.fixture(scope="module")
def locator(twin):
    model = ProjectiveCameraModel(twin.camera_matrix("top"))
    return TargetLocator.for_cube(model, twin.table_height_mm, twin.cube_size_mm)


def _frame(twin, tool_mm=AWAY_MM, cube_xy=(230.0, 0.0)):
    twin.move_to(tool_mm)
    twin.place_cube(*cube_xy)
    twin.settle(0.5)
    return twin.render("top")


def test_a_red_mug_beside_the_cube_is_no_target_with_the_reason(twin, locator) -> None:
    frame = _frame(twin)
    cube = locator.locate(frame)
    assert cube.found and cube.detection.candidates == 1
    colour = frame[locator.detector.mask(frame) > 0].mean(axis=0)
    mug = frame.copy()
    radius = int(round(np.sqrt(1.3 * cube.detection.area_px / np.pi)))
    cv2.circle(mug, (150, 130), radius, tuple(int(c) for c in colour), -1)
    seen = locator.locate(mug)
    assert not seen.found and seen.point_mm is None
    assert "two cube-sized blobs" in seen.reason and "another red object" in seen.reason, seen.reason
    # A speck of red (a tenth of the cube) is noise, not a second candidate.
    speck = int(round(np.sqrt(0.1 * cube.detection.area_px / np.pi)))
    cv2.circle(frame, (150, 130), speck, tuple(int(c) for c in colour), -1)
    assert locator.locate(frame).found


def test_a_cube_cut_by_the_image_edge_is_no_target_with_the_reason(twin, locator) -> None:
    frame = _frame(twin, cube_xy=(230.0, 312.0))  # its centre 9 px from the left edge, its side ~25 px
    assert twin.project_mm("top", twin.cube_position_mm())[0] < 12
    seen = locator.locate(frame)
    assert not seen.found and "touches the image edge" in seen.reason, seen.reason


def test_an_arm_link_over_the_cube_holds_the_estimate_or_is_no_target(twin, locator) -> None:
    reward = ReachReward()
    tracker = TargetTracker(locator, reward, occlusion_radius_mm=60.0, arm_links=arm_link_points_mm)
    free = _frame(twin)
    assert tracker.observe(free, twin.position_mm())
    estimate = tracker.state.position_mm.copy()
    covered = _frame(twin, OVER_PART_OF_CUBE_MM)
    tool = twin.position_mm()
    assert np.linalg.norm(tool[:2] - estimate[:2]) > 70.0  # beyond the tool-radius rule
    assert locator.locate(covered).found  # half a cube is still a blob, pulled off the cube's centre
    # Without the arm's links the tracker takes the half-covered blob and its estimate moves.
    blind = TargetTracker(locator, reward, occlusion_radius_mm=60.0)
    blind.observe(free, None)
    blind.observe(covered, tool)
    assert np.linalg.norm(blind.state.position_mm - estimate) > 1.0
    # With them it holds the estimate it had ...
    assert not tracker.observe(covered, tool)
    np.testing.assert_array_equal(tracker.state.position_mm, estimate)
    assert tracker.state.covered and tracker.state.held == 1
    # ... and with none yet (after a reset) it is no target, with the reason.
    tracker.forget()
    tracker.observe(covered, tool)
    assert tracker.state.position_mm is None and tracker.state.reason == ARM_COVERING
    assert tracker.reward_for(tool) is None
    # Once the arm is away the cube is found again.
    assert tracker.observe(free, np.asarray(AWAY_MM))
    np.testing.assert_allclose(tracker.state.position_mm, estimate, atol=0.2)


def test_a_cube_gone_from_an_uncovered_place_drops_the_estimate(twin, locator) -> None:
    tracker = TargetTracker(locator, ReachReward(), arm_links=arm_link_points_mm)
    assert tracker.observe(_frame(twin), np.asarray(AWAY_MM))
    twin.hide_cube()
    assert tracker.observe(twin.render("top"), np.asarray(AWAY_MM))  # dropped: the estimate changed
    assert tracker.state.position_mm is None and "no pixels of the target colour" in tracker.state.reason
    twin.show_cube()


def test_the_detector_settings_are_checked() -> None:
    from calibration.target import TargetDetectorConfig

    with pytest.raises(ValueError, match="max_second_blob_ratio"):
        TargetDetectorConfig(max_second_blob_ratio=0.0)
    config = TargetDetectorConfig.from_dict({"max_second_blob_ratio": 0.5, "edge_margin_px": 0})
    assert config.max_second_blob_ratio == 0.5 and config.edge_margin_px == 0
    assert TargetDetector(config).config is config
