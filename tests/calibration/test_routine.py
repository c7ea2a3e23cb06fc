"""The routine end to end on a synthetic tagged arm and two synthetic cameras, and its refusals."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.errors import CalibrationError
from calibration.interfaces import Arm, CameraSource, TwinCamera, as_camera_source
from calibration.routine import (
    CameraSamples,
    PoseGrid,
    QualityThresholds,
    TopUp,
    collect_tag_samples,
    fit_camera_calibration,
    format_quality_report,
)
from tests.calibration.conftest import TAG_ID, TAG_OFFSET_MM, FakeArm, SceneCamera, front_camera, top_camera

SMALL_GRID = PoseGrid(heights_mm=(30.0, 90.0, 150.0), n_stretch=4, n_angle=4)


@pytest.fixture(scope="module")
def collection():
    arm = FakeArm()
    cameras = {"top": SceneCamera(top_camera(), arm), "front": SceneCamera(front_camera(), arm)}
    return collect_tag_samples(arm, cameras, SMALL_GRID.poses(seed=0), TAG_ID, TAG_OFFSET_MM)


def test_pose_grid_covers_heights_and_stays_in_the_annulus() -> None:
    poses = PoseGrid().poses(seed=1)
    assert poses.shape == (5 * 5 * 4, 3)
    assert sorted(set(np.round(poses[:, 2] / 40))) == sorted(
        set(np.round(np.array(PoseGrid().heights_mm) / 40))
    )
    stretch = np.hypot(poses[:, 0], poses[:, 1])
    assert stretch.min() > 150 and stretch.max() < 300
    assert not np.array_equal(poses, PoseGrid().poses(seed=2))
    with pytest.raises(ValueError, match="at least one"):
        PoseGrid(heights_mm=()).poses()


@pytest.mark.slow
def test_routine_collects_both_cameras_and_fits_within_targets(collection) -> None:
    assert collection.visited_poses == 48 and not collection.unreachable_poses
    for name in ("top", "front"):
        samples = collection.cameras[name]
        assert len(samples) >= 44, f"{name} missed {samples.missed_poses} poses"
        calibration = fit_camera_calibration(samples, TAG_ID, TAG_OFFSET_MM, seed=0)
        q = calibration.quality
        assert calibration.image_size == (640, 480)
        assert q.points_used + q.outliers_rejected + q.heldout_points + q.heldout_rejected == len(samples)
        assert q.reprojection_px.rms < 0.3
        assert q.heldout_mm.mean < 1.0 and q.heldout_mm.max < 2.5
        report = format_quality_report(calibration)
        assert f"camera {name}" in report and "held-out" in report


def test_unreachable_poses_are_skipped_and_listed() -> None:
    arm = FakeArm()
    poses = np.array([[200.0, 0.0, 60.0], [400.0, 0.0, 60.0], [0.0, 0.0, 60.0]])
    result = collect_tag_samples(arm, {"top": SceneCamera(top_camera(), arm)}, poses, TAG_ID, TAG_OFFSET_MM)
    assert result.visited_poses == 1 and len(result.unreachable_poses) == 2
    assert len(result.cameras["top"]) == 1

    class NoReachabilityQuery:  # an arm that only raises, like a plain driver
        def __init__(self) -> None:
            self.inner = FakeArm()

        def move_to(self, xyz_mm):
            self.inner.move_to(xyz_mm)

        def position_mm(self):
            return self.inner.position_mm()

    plain = NoReachabilityQuery()
    assert isinstance(plain, Arm)
    result = collect_tag_samples(
        plain, {"top": SceneCamera(top_camera(), plain.inner)}, poses, TAG_ID, TAG_OFFSET_MM
    )
    assert result.visited_poses == 1 and len(result.unreachable_poses) == 2


def test_too_few_detections_are_refused_with_advice(collection) -> None:
    few = CameraSamples(
        "top",
        (640, 480),
        collection.cameras["top"].points_mm[:10],
        collection.cameras["top"].pixels[:10],
        missed_poses=30,
    )
    with pytest.raises(CalibrationError, match=r"only 10 tag detections \(30 poses.*more poses.*lighting"):
        fit_camera_calibration(few, TAG_ID, TAG_OFFSET_MM)


def test_residuals_above_threshold_are_refused(collection) -> None:
    samples = collection.cameras["front"]
    rng = np.random.default_rng(0)
    noisy = CameraSamples(
        "front", samples.image_size, samples.points_mm, [p + rng.normal(0, 0.9, 2) for p in samples.pixels]
    )
    with pytest.raises(CalibrationError, match="reprojection RMS .* exceeds 0.5 px"):
        fit_camera_calibration(noisy, TAG_ID, TAG_OFFSET_MM, QualityThresholds(max_reprojection_rms_px=0.5))
    with pytest.raises(CalibrationError, match="held-out 3-D error"):
        fit_camera_calibration(samples, TAG_ID, TAG_OFFSET_MM, QualityThresholds(max_heldout_max_mm=0.01))


def test_many_outliers_are_refused(collection) -> None:
    samples = collection.cameras["top"]
    pixels = [p + (40.0 if i % 3 == 0 else 0.0) for i, p in enumerate(samples.pixels)]
    broken = CameraSamples("top", samples.image_size, samples.points_mm, pixels)
    with pytest.raises(CalibrationError, match="disagree with the fitted camera"):
        fit_camera_calibration(broken, TAG_ID, TAG_OFFSET_MM)


def test_camera_sources_and_twin_adapter() -> None:
    frame = np.zeros((4, 4, 3), np.uint8)
    assert as_camera_source(lambda: frame).grab() is frame

    class Renderer:
        camera_names = ("top",)

        def render(self, camera, width, height):
            return np.zeros((height, width, 3), np.uint8)

    camera = TwinCamera(Renderer(), "top", 32, 24)
    assert isinstance(camera, CameraSource) and camera.grab().shape == (24, 32, 3)
    with pytest.raises(ValueError, match="no camera 'side'"):
        TwinCamera(Renderer(), "side")
    with pytest.raises(TypeError, match="grab"):
        as_camera_source(42)


def test_a_camera_that_lacks_points_is_named_with_the_heights_it_sees_the_tag_at(collection) -> None:
    samples = collection.cameras["front"]
    assert len(samples.pose_heights_mm) == collection.visited_poses == len(samples.pose_seen)
    # As the twin's oblique front camera: the tag only seen from the higher poses.
    heights = np.repeat([30.0, 70.0, 110.0, 150.0], 10)
    seen = np.array([False] * 20 + [True] * 4 + [False] * 6 + [True] * 8 + [False] * 2)
    few = CameraSamples("front", (640, 480), samples.points_mm[:12], samples.pixels[:12], missed_poses=28,
                        pose_heights_mm=list(heights), pose_seen=list(seen))
    with pytest.raises(CalibrationError) as refused:
        fit_camera_calibration(few, TAG_ID, TAG_OFFSET_MM)
    message = str(refused.value)
    assert message.startswith("camera 'front': only 12 tag detections (28 poses without a detection), need at least 24")
    assert "tool heights 30 mm 0/10, 70 mm 0/10, 110 mm 4/10, 150 mm 8/10" in message, message
    assert "heights_m and grid, or --heights and --grid" in message and "\n" not in message


class LowOnlyCamera(SceneCamera):
    """A camera that sees the tag only while the tool is below 50 mm (as the webcam profile's blurred front camera
    sees it mostly from the lowest poses); above, a frame without the tag."""

    def grab(self) -> np.ndarray:
        if self.arm.position_mm()[2] < 50.0:
            return super().grab()
        return self._background.copy()


def test_a_camera_short_of_points_gets_extra_poses_where_it_saw_the_tag() -> None:
    arm = FakeArm()
    cameras = {"top": SceneCamera(top_camera(), arm), "front": LowOnlyCamera(front_camera(), arm)}
    grid = PoseGrid(heights_mm=(30.0, 90.0, 150.0), n_stretch=3, n_angle=3)  # 9 poses at 30 mm
    plain = collect_tag_samples(arm, cameras, grid.poses(seed=0), TAG_ID, TAG_OFFSET_MM)
    assert len(plain.cameras["front"]) == 9 and plain.top_up_poses == 0
    topped = collect_tag_samples(arm, cameras, grid.poses(seed=0), TAG_ID, TAG_OFFSET_MM,
                                 top_up=TopUp(min_points=12, margin=4, max_poses=20), seed=0)
    front = topped.cameras["front"]
    assert len(front) == 16, front.seen_by_height()  # min_points + margin, then it stops
    assert 7 <= topped.top_up_poses <= 20 and topped.visited_poses == 27 + topped.top_up_poses
    extra = np.asarray(front.pose_heights_mm[27:])
    assert len(extra) == topped.top_up_poses and np.all(extra < 50.0)  # near the poses where it saw the tag
    assert len(topped.cameras["top"]) == 27 + topped.top_up_poses  # the top camera keeps every extra point too
    capped = collect_tag_samples(arm, cameras, grid.poses(seed=0), TAG_ID, TAG_OFFSET_MM,
                                 top_up=TopUp(min_points=30, margin=0, max_poses=5), seed=0)
    assert capped.top_up_poses == 5 and len(capped.cameras["front"]) <= 14  # the budget holds


def test_a_camera_that_never_saw_the_tag_gets_no_extra_poses() -> None:
    arm = FakeArm()

    class Blind:
        def grab(self) -> np.ndarray:
            return np.zeros((480, 640, 3), np.uint8)

    grid = PoseGrid(heights_mm=(90.0,), n_stretch=2, n_angle=2)
    result = collect_tag_samples(arm, {"top": SceneCamera(top_camera(), arm), "blind": Blind()}, grid.poses(0),
                                 TAG_ID, TAG_OFFSET_MM, top_up=TopUp(min_points=2, margin=0), seed=0)
    assert result.top_up_poses == 0 and len(result.cameras["blind"]) == 0  # nowhere to look: the gate says so
    with pytest.raises(ValueError, match="TopUp"):
        TopUp(max_poses=-1)
