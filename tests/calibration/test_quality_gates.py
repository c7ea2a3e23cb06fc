"""The quality gates on realistic noise: the issue's two refused setups are accepted, wrong maps are not."""

from __future__ import annotations

import re

import numpy as np
import pytest

from calibration.camera_model import back_projection_errors_mm, fit_lens_camera, fit_projective_camera
from calibration.errors import CalibrationError
from calibration.routine import (
    CameraSamples,
    PoseGrid,
    QualityThresholds,
    fit_camera_calibration,
    gate_on_table,
    on_table_height_warning,
)
from calibration.simulated import simulate_samples, twin_like_top_camera, webcam_top_camera
from calibration.storage import load_calibration, save_calibration
from calibration.twin_eval import random_cube_spot

TAG_OFFSET = (0.0, 0.0, 90.0)


def _tags(seed: int) -> np.ndarray:
    return PoseGrid().poses(seed) + np.array(TAG_OFFSET)


def _on_table_errors(model, camera, seed: int, n: int = 50) -> np.ndarray:
    rng = np.random.default_rng(seed)
    cube = np.array([[*random_cube_spot(rng), 12.5] for _ in range(n)])
    return back_projection_errors_mm(model, cube, camera.project(cube))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_mm_arm_noise_without_distortion_is_accepted(seed: int) -> None:
    """Issue scenario 1: the twin's top camera, the arm misreporting its position by 1 mm."""
    camera = twin_like_top_camera()
    rng = np.random.default_rng(seed)
    samples, _ = simulate_samples(camera, _tags(seed), rng, arm_sigma_mm=1.0, pixel_sigma=0.2)
    calibration = fit_camera_calibration(samples, 0, TAG_OFFSET, seed=seed)
    q = calibration.quality
    assert q.outliers_rejected == 0 and q.heldout_rejected == 0
    assert q.heldout_mm.count == q.heldout_points + q.heldout_rejected  # every held-out point is measured
    table = _on_table_errors(calibration.model, camera, seed)
    assert table.mean() < 1.5 and table.max() < 3.5, (table.mean(), table.max())
    # The old bars (2 px RANSAC, 1 px RMS) refuse the very same data.
    with pytest.raises(CalibrationError):
        fit_camera_calibration(
            samples, 0, TAG_OFFSET, QualityThresholds(ransac_threshold_px=2.0, max_reprojection_rms_px=1.0), seed=seed
        )


@pytest.mark.parametrize("with_intrinsics", [False, True])
def test_wide_webcam_with_strong_distortion_is_accepted(with_intrinsics: bool) -> None:
    """Issue scenario 2: 450 mm above the table, 75 deg field of view, k1 = -0.3, a perfect arm."""
    camera = webcam_top_camera(-0.3)
    rng = np.random.default_rng(3)
    samples, _ = simulate_samples(camera, _tags(3), rng, arm_sigma_mm=0.0, pixel_sigma=0.2)
    lens = camera.lens if with_intrinsics else None
    calibration = fit_camera_calibration(samples, 0, TAG_OFFSET, lens=lens, seed=3)
    assert calibration.model.lens is not None  # known, or estimated by the radial fit
    table = _on_table_errors(calibration.model, camera, 4)
    assert table.mean() < 0.5 and table.max() < 1.5, (table.mean(), table.max())
    # Without the lens model a plain 3x4 map cannot explain the corners: tens of px off, refused.
    with pytest.raises(CalibrationError, match="disagree|reprojection RMS"):
        fit_camera_calibration(samples, 0, TAG_OFFSET, seed=3, estimate_radial=False)


def test_lens_fit_recovers_the_pose_and_round_trips() -> None:
    camera = webcam_top_camera(-0.3)
    points = _tags(5)
    pixels = camera.project(points)
    seen = camera.in_view(pixels)
    fit = fit_lens_camera(points[seen], pixels[seen], camera.lens, ransac_threshold_px=2.0)
    assert fit.inliers.all() and fit.residuals_px.max() < 1e-3
    np.testing.assert_allclose(fit.model.camera_centre_mm(), camera.centre_mm, atol=1e-3)
    back = fit.model.back_project_at_height(pixels[seen], points[seen, 2])
    np.testing.assert_allclose(back, points[seen], atol=1e-3)
    radial = fit_projective_camera(points[seen], pixels[seen], ransac_threshold_px=2.0, radial_image_size=(640, 480))
    assert radial.residuals_px.max() < 0.5


def test_held_out_points_far_from_the_map_are_counted_and_gated() -> None:
    camera = twin_like_top_camera()
    rng = np.random.default_rng(7)
    samples, _ = simulate_samples(camera, _tags(7), rng, arm_sigma_mm=0.5, pixel_sigma=0.2)
    # Corrupt a third of all detections: some land in the held-out set, which the old check silently dropped.
    pixels = [p + (60.0 if i % 3 == 0 else 0.0) for i, p in enumerate(samples.pixels)]
    broken = CameraSamples("top", samples.image_size, samples.points_mm, pixels)
    loose = QualityThresholds(max_outlier_fraction=0.5, max_heldout_mean_mm=1e3, max_heldout_max_mm=1e3)
    with pytest.raises(CalibrationError, match="held-out detections are more than"):
        fit_camera_calibration(broken, 0, TAG_OFFSET, loose, seed=7)
    accepting = QualityThresholds(
        max_outlier_fraction=0.5, max_heldout_rejected_fraction=0.9, max_heldout_mean_mm=1e3, max_heldout_max_mm=1e3
    )
    q = fit_camera_calibration(broken, 0, TAG_OFFSET, accepting, seed=7).quality
    assert q.heldout_rejected > 0 and q.heldout_mm.count == q.heldout_points + q.heldout_rejected
    assert q.heldout_mm.max > 20.0  # the dropped points are in the figures


def test_on_table_gate_and_its_figures_are_saved(tmp_path) -> None:
    camera = twin_like_top_camera()
    samples, _ = simulate_samples(camera, _tags(0), np.random.default_rng(0), 0.5, 0.2)
    calibration = fit_camera_calibration(samples, 0, TAG_OFFSET, seed=0)
    checked = gate_on_table(calibration, np.array([0.8, 1.2, 2.0]))
    assert checked.quality.on_table_mm.count == 3
    path = save_calibration(checked, tmp_path / "top.yaml")
    assert load_calibration(path).quality.on_table_mm.max == pytest.approx(2.0)
    assert load_calibration(save_calibration(calibration, tmp_path / "plain.yaml")).quality.on_table_mm is None
    with pytest.raises(CalibrationError, match="cube located with error mean .* the limit is"):
        gate_on_table(calibration, np.array([9.0, 12.0, 15.0]))


def test_the_on_table_height_figure_is_saved_warned_about_and_a_bad_one_refused(tmp_path) -> None:
    import dataclasses

    from sslrl.bringup.doctor import quality_problems

    camera = twin_like_top_camera()
    samples, _ = simulate_samples(camera, _tags(0), np.random.default_rng(0), 0.5, 0.2)
    calibration = fit_camera_calibration(samples, 0, TAG_OFFSET, seed=0)
    checked = gate_on_table(calibration, np.array([0.8, 1.2, 2.0]), height_error_mm=-3.25)
    loaded = load_calibration(save_calibration(checked, tmp_path / "top.yaml"))
    assert loaded.quality.on_table_height_error_mm == pytest.approx(-3.25)
    assert quality_problems(loaded) == []
    assert load_calibration(save_calibration(calibration, tmp_path / "plain.yaml")).quality \
        .on_table_height_error_mm is None
    assert on_table_height_warning(loaded) is None
    high = dataclasses.replace(loaded, quality=dataclasses.replace(loaded.quality, on_table_height_error_mm=20.0))
    high = load_calibration(save_calibration(high, tmp_path / "high.yaml"))
    assert quality_problems(high) == [] and "+20.0 mm off its height" in on_table_height_warning(high)
    nan = float("nan")
    bad = dataclasses.replace(loaded, quality=dataclasses.replace(loaded.quality, on_table_height_error_mm=nan))
    (problem,) = quality_problems(load_calibration(save_calibration(bad, tmp_path / "bad.yaml")))
    assert "on_table_height_error_mm not a valid number" in problem
    with pytest.raises(CalibrationError, match="not found at 1 of 2"):
        gate_on_table(calibration, np.array([1.0, np.inf]))


def test_thresholds_are_checked_and_read_from_a_mapping() -> None:
    assert QualityThresholds.from_dict({"max_heldout_max_mm": 8}).max_heldout_max_mm == 8.0
    with pytest.raises(ValueError, match="unknown calibration quality thresholds"):
        QualityThresholds.from_dict({"max_rms": 1.0})
    with pytest.raises(ValueError, match="finite number > 0"):
        QualityThresholds(max_heldout_mean_mm=float("nan"))


def test_radial_estimate_stays_monotonic() -> None:
    from calibration.camera_model import _radial_is_monotonic

    assert _radial_is_monotonic(-0.3, 0.05) and _radial_is_monotonic(0.0, 0.0)
    assert not _radial_is_monotonic(-0.6, 0.0)  # folds the image corners back inwards
    camera = webcam_top_camera(-0.3)
    samples, _ = simulate_samples(camera, _tags(2), np.random.default_rng(2), 1.0, 0.3)
    lens = fit_camera_calibration(samples, 0, TAG_OFFSET, seed=2).model.lens
    assert _radial_is_monotonic(*lens.dist_coeffs[:2])


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_tag_offset_20_mm_off_in_z_is_refused_by_the_on_table_height(seed: int) -> None:
    """A wrong z offset moves every calibration point alike: the fit and the held-out figures are as good as a
    right one, the cube is found within a few mm, and only the height the map implies for it shows the error."""
    from calibration.routine import on_table_height_error_mm

    camera = webcam_top_camera(-0.3)
    rng = np.random.default_rng(seed)
    good, _ = simulate_samples(camera, _tags(seed), rng, arm_sigma_mm=1.5, pixel_sigma=0.3)
    wrong = CameraSamples(good.camera, good.image_size, [p + [0.0, 0.0, 20.0] for p in good.points_mm], good.pixels)
    believed = np.array([[*random_cube_spot(rng), 12.5] for _ in range(8)])
    seen = camera.project(believed + rng.normal(0.0, 1.5, believed.shape) * [1, 1, 0])  # the arm's error
    figures = {}
    for name, samples, offset in (("good", good, TAG_OFFSET), ("wrong", wrong, (0.0, 0.0, 110.0))):
        calibration = fit_camera_calibration(samples, 0, offset, seed=seed)
        located = calibration.model.back_project_at_height(seen, 12.5)
        errors = np.linalg.norm(located - believed, axis=1)
        figures[name] = (calibration, errors, on_table_height_error_mm(calibration.model, believed, located))
    calibration, errors, height = figures["good"]
    assert abs(height) < 8.0
    assert gate_on_table(calibration, errors, height_error_mm=height).quality.on_table_mm.count == 8
    calibration, errors, height = figures["wrong"]
    assert height == pytest.approx(20.0, abs=8.0)
    assert calibration.quality.heldout_mm.mean < 3.0 and errors.mean() < 8.0  # nothing else looks wrong
    # a warning, saved with the calibration, not a refusal (a few spots make the figure noisy)
    warned = gate_on_table(calibration, errors, QualityThresholds(max_on_table_mean_mm=8.0, max_on_table_max_mm=20.0),
                           height_error_mm=height)
    assert warned.quality.on_table_height_error_mm == pytest.approx(height)
    assert re.search(r"\+\d+\.\d mm off its height .* check the tag offset's z", on_table_height_warning(warned))
