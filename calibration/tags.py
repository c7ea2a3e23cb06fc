"""AprilTag (tag36h11) detection with pyapriltags.

Coordinates come back in raw image pixels with OpenCV's convention (centre of the top-left pixel at (0, 0)).
The AprilTag library puts that pixel's centre at (0.5, 0.5); we shift by half a pixel so that tag centres,
colour-blob centroids and the camera model all agree.
When lens intrinsics are known, the frame is undistorted before detection (straight tag edges give better
corners) and the results are mapped back to raw pixels, so callers never see two pixel frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from pyapriltags import Detector

from calibration.camera_model import LensDistortion
from calibration.images import image_size, to_gray

TAG_FAMILY = "tag36h11"
APRILTAG_PIXEL_OFFSET = 0.5  # apriltag pixel-centre convention minus OpenCV's


@dataclass(frozen=True)
class TagDetection:
    """One detected tag; pixel coordinates are raw image pixels (OpenCV convention)."""

    tag_id: int
    center_px: np.ndarray  # (2,) image of the tag centre (exact under perspective, from the homography)
    corners_px: np.ndarray  # (4, 2) outer corners of the black border, in the library's order
    decision_margin: float  # how clearly the code bits were read; low values mean blur, glare or a small tag
    hamming: int  # corrected bit errors

    @property
    def side_px(self) -> float:
        """Mean edge length, a quick check of how large the tag appears."""
        return float(np.mean(np.linalg.norm(self.corners_px - np.roll(self.corners_px, 1, axis=0), axis=1)))


class TagDetector:
    """Detect tag36h11 tags in RGB or grayscale uint8 frames.

    ``quad_decimate=1`` keeps full resolution: a tag seen from 0.5 m at 640x480 is only ~30 px wide and
    decimation would lose it. ``upsample=2`` enlarges the frame (bicubic) before detection, which finds more
    of the small, strongly foreshortened tags that an oblique camera sees (the twin's front camera).
    ``min_decision_margin`` drops the weak decodes that are usually false positives.
    """

    def __init__(
        self,
        quad_decimate: float = 1.0,
        quad_sigma: float = 0.0,
        refine_edges: bool = True,
        decode_sharpening: float = 0.25,
        nthreads: int = 1,
        max_hamming: int = 0,
        min_decision_margin: float = 20.0,
        lens: LensDistortion | None = None,
        upsample: int = 1,
    ) -> None:
        if quad_decimate < 1.0:
            raise ValueError(f"quad_decimate must be >= 1, got {quad_decimate}")
        if upsample < 1:
            raise ValueError(f"upsample must be an integer >= 1, got {upsample}")
        self.upsample = int(upsample)
        self._detector = Detector(
            families=TAG_FAMILY,
            nthreads=nthreads,
            quad_decimate=quad_decimate,
            quad_sigma=quad_sigma,
            refine_edges=int(refine_edges),
            decode_sharpening=decode_sharpening,
        )
        self.max_hamming = max_hamming
        self.min_decision_margin = min_decision_margin
        self.lens = lens
        self._undistort_maps: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def detect(self, image: np.ndarray) -> list[TagDetection]:
        """All tags that pass the quality gates, sorted by id."""
        gray = to_gray(image, "tag detector input")
        if self.lens is not None:
            gray = self._undistort(gray)
        if self.upsample > 1:
            gray = cv2.resize(gray, None, fx=self.upsample, fy=self.upsample, interpolation=cv2.INTER_CUBIC)
        found = []
        for det in self._detector.detect(gray):
            if det.hamming > self.max_hamming or det.decision_margin < self.min_decision_margin:
                continue
            # Library convention -> OpenCV convention, then undo the enlargement (pixel centres map as
            # x_big = f * x + (f - 1) / 2 under cv2.resize).
            center = self._to_frame(np.asarray(det.center, dtype=np.float64) - APRILTAG_PIXEL_OFFSET)
            corners = self._to_frame(np.asarray(det.corners, dtype=np.float64) - APRILTAG_PIXEL_OFFSET)
            if self.lens is not None:
                center = self.lens.distort_pixels(center[None])[0]
                corners = self.lens.distort_pixels(corners)
            found.append(
                TagDetection(int(det.tag_id), center, corners, float(det.decision_margin), int(det.hamming))
            )
        return sorted(found, key=lambda d: d.tag_id)

    def detect_id(self, image: np.ndarray, tag_id: int) -> TagDetection | None:
        """The tag with ``tag_id``, or None when it is not visible or seen more than once (ambiguous)."""
        matches = [d for d in self.detect(image) if d.tag_id == tag_id]
        return matches[0] if len(matches) == 1 else None

    def _to_frame(self, pixels: np.ndarray) -> np.ndarray:
        f = self.upsample
        return pixels if f == 1 else (pixels - (f - 1) / 2.0) / f

    def _undistort(self, gray: np.ndarray) -> np.ndarray:
        assert self.lens is not None
        size = image_size(gray)
        if size not in self._undistort_maps:
            k = self.lens.camera_matrix
            self._undistort_maps[size] = cv2.initUndistortRectifyMap(
                k, self.lens.dist_coeffs, None, k, size, cv2.CV_32FC1
            )
        map_x, map_y = self._undistort_maps[size]
        return cv2.remap(gray, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
