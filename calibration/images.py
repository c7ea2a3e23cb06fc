"""Image validation shared by the tag and target detectors.

Every detector takes camera frames as ``HxWx3 uint8 RGB`` arrays (the ROS ``rgb8`` encoding and the twin's
render format). Anything else is refused here with a message that names the problem and the fix, instead of
failing somewhere inside OpenCV with an assertion.
"""

from __future__ import annotations

import cv2
import numpy as np

from calibration.errors import ImageFormatError


def _describe(image: object) -> str:
    if isinstance(image, np.ndarray):
        return f"array of shape {image.shape} and dtype {image.dtype}"
    return f"object of type {type(image).__name__}"


def check_rgb_image(image: object, what: str = "image") -> np.ndarray:
    """Return ``image`` unchanged if it is a non-empty HxWx3 uint8 array, else raise ImageFormatError."""
    if not isinstance(image, np.ndarray):
        raise ImageFormatError(f"{what} must be a numpy array (HxWx3 uint8 RGB), got {_describe(image)}")
    if image.size == 0:
        raise ImageFormatError(
            f"{what} is empty ({_describe(image)}): the camera returned no pixels; "
            "check that the camera is streaming"
        )
    if image.dtype != np.uint8:
        raise ImageFormatError(
            f"{what} must have dtype uint8, got {_describe(image)}; convert floats in "
            "[0, 1] with (image * 255).round().astype(np.uint8)"
        )
    if image.ndim != 3 or image.shape[2] != 3:
        raise ImageFormatError(
            f"{what} must be HxWx3 RGB, got {_describe(image)}; drop an alpha channel "
            "with image[..., :3] and stack a grayscale image to three channels"
        )
    return image


def to_gray(image: object, what: str = "image") -> np.ndarray:
    """Grayscale uint8 view of an RGB image; a 2-D uint8 array is accepted as already grayscale."""
    if isinstance(image, np.ndarray) and image.ndim == 2:
        if image.size == 0:
            raise ImageFormatError(f"{what} is empty ({_describe(image)})")
        if image.dtype != np.uint8:
            raise ImageFormatError(f"{what} must have dtype uint8, got {_describe(image)}")
        return np.ascontiguousarray(image)
    rgb = check_rgb_image(image, what)
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def image_size(image: np.ndarray) -> tuple[int, int]:
    """(width, height) of an image, the order OpenCV and the saved calibrations use."""
    return int(image.shape[1]), int(image.shape[0])
