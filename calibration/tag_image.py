"""AprilTag tag36h11 images generated locally (no downloaded assets).

OpenCV's aruco module carries the tag36h11 code table, so the twin can texture its end effector
and tests can draw synthetic scenes with tags that pyapriltags detects.
"""

from __future__ import annotations

import cv2
import numpy as np

# tag36h11: 6x6 data bits inside a one-bit black border; OpenCV draws the black border only.
TAG36H11_BITS = 8  # black border + 6 data bits + black border, per side


def tag36h11_image(tag_id: int, pixels_per_bit: int = 16, white_border_bits: int = 1) -> np.ndarray:
    """Return a grayscale uint8 tag image with a white quiet zone around it.

    The result is square, ``(TAG36H11_BITS + 2 * white_border_bits) * pixels_per_bit`` pixels wide.
    The white quiet zone is needed for detection: the tag's outer black border must be surrounded by white.
    """
    if not 0 <= tag_id < 587:
        raise ValueError(f"tag36h11 ids are 0..586, got {tag_id}")
    if pixels_per_bit < 1 or white_border_bits < 0:
        raise ValueError("pixels_per_bit must be >= 1 and white_border_bits >= 0")
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    tag = cv2.aruco.generateImageMarker(dictionary, tag_id, TAG36H11_BITS * pixels_per_bit)
    pad = white_border_bits * pixels_per_bit
    return np.pad(tag, pad, mode="constant", constant_values=255)
