"""Malformed frames give clear errors from every detector, before OpenCV sees them."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.errors import ImageFormatError
from calibration.images import check_rgb_image, to_gray
from calibration.tags import TagDetector
from calibration.target import TargetDetector

BAD_FRAMES = [
    (np.zeros((48, 64, 3), np.float32), "dtype uint8"),
    (np.zeros((48, 64, 4), np.uint8), "HxWx3 RGB"),
    (np.zeros((48, 64, 1), np.uint8), "HxWx3 RGB"),
    (np.zeros((0, 64, 3), np.uint8), "empty"),
    ([[0, 1], [2, 3]], "numpy array"),
    (None, "numpy array"),
]


@pytest.mark.parametrize(("frame", "message"), BAD_FRAMES)
def test_check_rgb_image_names_the_problem(frame, message: str) -> None:
    with pytest.raises(ImageFormatError, match=message):
        check_rgb_image(frame, "frame")


@pytest.mark.parametrize(("frame", "message"), BAD_FRAMES)
def test_detectors_refuse_malformed_frames(frame, message: str) -> None:
    with pytest.raises(ImageFormatError, match=message):
        TargetDetector().detect(frame)
    with pytest.raises(ImageFormatError):
        TagDetector().detect(frame)


def test_target_detector_needs_colour_and_tag_detector_accepts_gray() -> None:
    gray = np.full((48, 64), 128, np.uint8)
    with pytest.raises(ImageFormatError, match="HxWx3"):
        TargetDetector().detect(gray)
    assert TagDetector().detect(gray) == []
    with pytest.raises(ImageFormatError, match="dtype uint8"):
        to_gray(gray.astype(np.uint16))
    with pytest.raises(ImageFormatError, match="empty"):
        to_gray(np.zeros((0, 5), np.uint8))


def test_image_format_error_is_a_value_error() -> None:
    assert issubclass(ImageFormatError, ValueError)
