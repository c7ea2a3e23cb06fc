"""The projective map: fit recovers a known camera, is robust to outliers, round-trips, refuses bad data."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.camera_model import (
    LensDistortion,
    ProjectiveCameraModel,
    back_projection_errors_mm,
    fit_projective_camera,
)
from calibration.errors import CalibrationError
from tests.calibration.conftest import front_camera, top_camera


def workspace_points(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(150, 300, n), rng.uniform(-150, 150, n), rng.uniform(20, 160, n)])


@pytest.mark.parametrize("camera_factory", [top_camera, front_camera])
def test_fit_recovers_camera_from_noisy_points_with_outliers(camera_factory) -> None:
    camera = camera_factory()
    world = workspace_points(80, seed=1)
    rng = np.random.default_rng(2)
    pixels = camera.project(world) + rng.normal(0, 0.15, (80, 2))
    bad = rng.choice(80, 12, replace=False)
    pixels[bad] += rng.uniform(15, 60, (12, 2)) * rng.choice([-1, 1], (12, 2))
    fit = fit_projective_camera(world, pixels)
    assert set(np.flatnonzero(~fit.inliers)) == set(bad)
    assert fit.inlier_stats.rms < 0.3
    check = workspace_points(50, seed=3)
    errors = back_projection_errors_mm(fit.model, check, camera.project(check))
    assert errors.mean() < 0.3 and errors.max() < 1.0
    np.testing.assert_allclose(fit.model.camera_centre_mm(), camera.centre_mm, atol=5.0)


def test_round_trip_pixel_to_point_to_pixel() -> None:
    camera = front_camera()
    model = ProjectiveCameraModel(camera.projection)
    rng = np.random.default_rng(4)
    pixels = np.column_stack([rng.uniform(50, 590, 40), rng.uniform(50, 430, 40)])
    heights = rng.uniform(0, 150, 40)
    points = model.back_project_at_height(pixels, heights)
    np.testing.assert_allclose(points[:, 2], heights)
    np.testing.assert_allclose(model.project(points), pixels, atol=1e-6)
    # And point -> pixel -> point, single-point form.
    point = np.array([230.0, -40.0, 55.0])
    np.testing.assert_allclose(model.back_project_at_height(model.project(point), point[2]), point, atol=1e-6)


def test_round_trip_through_lens_distortion() -> None:
    camera = top_camera()
    lens = LensDistortion(camera.camera_matrix, np.array([-0.25, 0.08, 0.001, -0.0005, 0.0]))
    model = ProjectiveCameraModel(camera.projection, lens)
    world = workspace_points(30, seed=5)
    raw = model.project(world)
    assert np.abs(raw - camera.project(world)).max() > 1.0  # distortion actually moves pixels
    np.testing.assert_allclose(model.back_project_at_height(raw, world[:, 2]), world, atol=1e-4)
    fit = fit_projective_camera(world, raw, lens=lens)
    assert fit.inlier_stats.max < 1e-3


def test_points_behind_the_camera_give_nan() -> None:
    model = ProjectiveCameraModel(top_camera().projection)
    assert np.all(np.isnan(model.project(np.array([220.0, 0.0, 900.0]))))  # above a downward camera
    assert model.depth_mm(np.array([220.0, 0.0, 0.0]))[0] == pytest.approx(650.0)


def test_too_few_points_are_refused_with_advice() -> None:
    camera = top_camera()
    world = workspace_points(5, seed=6)
    with pytest.raises(CalibrationError, match="need at least 6.*add poses"):
        fit_projective_camera(world, camera.project(world))


def test_points_in_one_plane_are_refused() -> None:
    camera = top_camera()
    world = workspace_points(40, seed=7)
    world[:, 2] = 80.0
    with pytest.raises(CalibrationError, match="several heights"):
        fit_projective_camera(world, camera.project(world))


def test_mismatched_or_non_finite_inputs_are_value_errors() -> None:
    world = workspace_points(10, seed=8)
    with pytest.raises(ValueError, match="10 robot points but 9 pixels"):
        fit_projective_camera(world, np.zeros((9, 2)))
    pixels = np.zeros((10, 2))
    pixels[3, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        fit_projective_camera(world, pixels)
    with pytest.raises(ValueError, match="3x4"):
        ProjectiveCameraModel(np.eye(3))
