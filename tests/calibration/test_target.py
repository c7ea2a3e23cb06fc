"""Colour-threshold target: red wrap-around, clean-up, area limits, no-target results, light changes, 3-D."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calibration.camera_model import ProjectiveCameraModel
from calibration.target import HsvRange, TargetDetector, TargetDetectorConfig, TargetLocator
from tests.calibration.conftest import background, draw_cube, top_camera

TABLE_MM, CUBE_MM = 0.0, 30.0


def hsv_colour(hue: int, sat: int = 220, val: int = 200) -> tuple[int, int, int]:
    pixel = cv2.cvtColor(np.array([[[hue, sat, val]]], np.uint8), cv2.COLOR_HSV2RGB)[0, 0]
    return tuple(int(v) for v in pixel)


@pytest.mark.parametrize("hue", [2, 8, 172, 178])
def test_red_on_both_sides_of_hue_zero_is_found(hue: int) -> None:
    image = background()
    cv2.rectangle(image, (300, 200), (339, 229), hsv_colour(hue), thickness=-1)
    found = TargetDetector().detect(image)
    assert found.found and found.candidates == 1
    np.testing.assert_allclose(found.centroid_px, [319.5, 214.5], atol=0.01)
    assert abs(found.area_px - 40 * 30) <= 4  # the opening rounds off the four corner pixels
    assert found.bbox == (300, 200, 40, 30)


@pytest.mark.parametrize("hue", [20, 60, 120, 150])
def test_other_hues_are_not_the_target(hue: int) -> None:
    image = background()
    cv2.rectangle(image, (300, 200), (339, 229), hsv_colour(hue), thickness=-1)
    result = TargetDetector().detect(image)
    assert not result.found and result.centroid_px is None and result.reason


def test_non_wrapping_range_for_another_colour() -> None:
    image = background()
    cv2.rectangle(image, (100, 100), (129, 129), hsv_colour(60), thickness=-1)
    config = TargetDetectorConfig(hsv=HsvRange(hue=(50, 70), saturation=(150, 255), value=(40, 255)))
    assert TargetDetector(config).detect(image).found
    assert not TargetDetector().detect(image).found


def test_largest_blob_wins_and_speckle_is_removed() -> None:
    image = background()
    red = hsv_colour(0)
    cv2.rectangle(image, (50, 50), (69, 69), red, thickness=-1)  # 400 px
    cv2.rectangle(image, (400, 300), (439, 339), red, thickness=-1)  # 1600 px
    rng = np.random.default_rng(0)
    for y, x in zip(rng.integers(0, 480, 200), rng.integers(0, 640, 200), strict=True):
        image[y, x] = red  # single-pixel noise, removed by the opening
    found = TargetDetector().detect(image)
    assert found.found and found.candidates == 2
    np.testing.assert_allclose(found.centroid_px, [419.5, 319.5], atol=0.01)


def test_area_limits_and_reasons() -> None:
    image = background()
    cv2.rectangle(image, (50, 50), (54, 54), hsv_colour(0), thickness=-1)  # 25 px < min area
    result = TargetDetector().detect(image)
    assert not result.found and "none with an area" in result.reason
    assert "no pixels" in TargetDetector().detect(background()).reason
    huge = np.zeros((480, 640, 3), np.uint8)
    huge[:] = hsv_colour(0)
    assert not TargetDetector().detect(huge).found  # a whole red frame is not a cube


def test_config_from_dict_and_validation() -> None:
    config = TargetDetectorConfig.from_dict(
        {"hsv": {"hue": [165, 12], "value": [30, 255]}, "min_area_px": 10}
    )
    assert config.hsv.hue == (165, 12) and config.hsv.saturation == HsvRange().saturation
    assert config.min_area_px == 10
    with pytest.raises(ValueError, match="unknown target detector settings"):
        TargetDetectorConfig.from_dict({"colour": "red"})
    with pytest.raises(ValueError, match="0..179"):
        HsvRange(hue=(170, 200))
    with pytest.raises(ValueError, match="low <= high"):
        HsvRange(saturation=(200, 100))
    with pytest.raises(ValueError, match="min_area_px"):
        TargetDetectorConfig(min_area_px=100, max_area_px=10)


@pytest.mark.parametrize("light", [0.7, 1.0, 1.3])
def test_cube_located_in_3d_under_light_changes(light: float) -> None:
    camera = top_camera()
    locator = TargetLocator.for_cube(ProjectiveCameraModel(camera.projection), TABLE_MM, CUBE_MM)
    rng = np.random.default_rng(int(light * 10))
    errors = []
    for _ in range(10):
        centre = np.array([rng.uniform(150, 300), rng.uniform(-150, 150), TABLE_MM + CUBE_MM / 2])
        image = draw_cube(background(light=light), camera, centre, CUBE_MM, light=light)
        location = locator.locate(image)
        assert location.found, location.reason
        errors.append(np.linalg.norm(location.point_mm - centre))
        assert location.point_mm[2] == pytest.approx(centre[2])
    assert max(errors) < 5.0
    assert not locator.locate(background(light=light)).found


def test_locator_reports_unreachable_plane() -> None:
    camera = top_camera()
    image = draw_cube(background(), camera, np.array([220.0, 0.0, 15.0]), CUBE_MM)
    above_camera = TargetLocator(
        ProjectiveCameraModel(camera.projection), blob_height_mm=900.0, target_height_mm=900.0
    )
    location = above_camera.locate(image)
    assert not location.found and "does not meet the plane" in location.reason
