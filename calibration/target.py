"""Colour-threshold target (cube) detection and its 3-D position through a camera map.

Pipeline: RGB -> HSV, threshold (hue may wrap around 0 for red), open then close the mask, keep connected
components within the area limits, take the largest, report its centroid. "No target" is a normal result
with a reason, never an exception: the reset routine uses it to decide to look again.

The detector refuses what it cannot be sure of: a second cube-sized blob (another red object: which is the
cube?) and a blob touching the image edge (cut off: its centroid is off by up to half the cube) are "no target"
with the reason, never the larger or the nearer guess. A blob the arm may be covering is the tracker's to judge
(``calibration.tracking``: it knows where the arm is).

Thresholds are on hue and saturation first; value has a low floor only. Scaling the light scales V (and
barely moves H and S), so a detector tuned this way keeps working with the scene 30% darker or brighter.

Which height? The mask holds every visible face, not only the top: seen from above at an angle, the cube's
silhouette is its top face swept along the image of a vertical edge. Both are centrally symmetric, so the
silhouette's centroid is (exactly under parallel projection, closely under perspective) the image of the
cube's *centre*, not of its top face. ``TargetLocator.for_cube`` therefore back-projects at the centre height
(table + size / 2). On the twin's top camera this gives 0.3 mm mean error against 1.3 mm at the top-face
height, whose error grows with the distance from the optical axis. Both heights stay parameters.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from calibration.camera_model import ProjectiveCameraModel
from calibration.images import check_rgb_image

OPENCV_HUE_MAX = 180  # OpenCV stores hue as degrees / 2 in 0..179


@dataclass(frozen=True)
class HsvRange:
    """Inclusive HSV bounds in OpenCV units (H 0..179, S and V 0..255); ``hue[0] > hue[1]`` wraps around 0."""

    hue: tuple[int, int] = (170, 10)
    saturation: tuple[int, int] = (120, 255)
    value: tuple[int, int] = (40, 255)

    def __post_init__(self) -> None:
        for name, (low, high), top in (
            ("hue", self.hue, OPENCV_HUE_MAX - 1),
            ("saturation", self.saturation, 255),
            ("value", self.value, 255),
        ):
            if not (0 <= low <= top and 0 <= high <= top):
                raise ValueError(f"{name} bounds must lie in 0..{top} (OpenCV units), got {(low, high)}")
            if name != "hue" and low > high:
                raise ValueError(f"{name} bounds must be (low, high) with low <= high, got {(low, high)}")

    def mask(self, hsv: np.ndarray) -> np.ndarray:
        s, v = self.saturation, self.value
        h0, h1 = self.hue
        if h0 <= h1:
            return cv2.inRange(hsv, (h0, s[0], v[0]), (h1, s[1], v[1]))
        # Red straddles hue 0: union of [h0, 179] and [0, h1].
        upper = cv2.inRange(hsv, (h0, s[0], v[0]), (OPENCV_HUE_MAX - 1, s[1], v[1]))
        lower = cv2.inRange(hsv, (0, s[0], v[0]), (h1, s[1], v[1]))
        return cv2.bitwise_or(upper, lower)


@dataclass(frozen=True)
class TargetDetectorConfig:
    """Colour, mask clean-up and blob-size limits of the target detector."""

    hsv: HsvRange = field(default_factory=HsvRange)
    open_kernel_px: int = 3  # removes speckle smaller than this
    close_kernel_px: int = 5  # fills small holes (specular highlights, edges)
    min_area_px: int = 40  # smaller blobs are noise
    max_area_px: int = 60_000  # larger blobs are not the cube (a red object in the background, a lit wall)
    # A second blob at least this fraction of the largest's area is another cube candidate: "no target".
    max_second_blob_ratio: float = 0.3
    edge_margin_px: int = 1  # a blob within this of the image border is cut off: "no target" (0: allowed)

    def __post_init__(self) -> None:
        if self.open_kernel_px < 0 or self.close_kernel_px < 0:
            raise ValueError("kernel sizes must be >= 0 (0 disables the step)")
        if not 0 < self.max_second_blob_ratio <= 1 or self.edge_margin_px < 0:
            raise ValueError(f"need 0 < max_second_blob_ratio <= 1 and edge_margin_px >= 0, got "
                             f"{self.max_second_blob_ratio}, {self.edge_margin_px}")
        if not 0 <= self.min_area_px <= self.max_area_px:
            raise ValueError(
                f"need 0 <= min_area_px <= max_area_px, got {self.min_area_px}, {self.max_area_px}"
            )

    @classmethod
    def from_dict(cls, doc: dict) -> TargetDetectorConfig:
        """Build from a YAML mapping such as ``{hsv: {hue: [170, 10], ...}, min_area_px: 40}``."""
        doc = dict(doc)
        hsv_doc = doc.pop("hsv", {}) or {}
        unknown = set(doc) - {"open_kernel_px", "close_kernel_px", "min_area_px", "max_area_px",
                              "max_second_blob_ratio", "edge_margin_px"}
        unknown |= {f"hsv.{k}" for k in set(hsv_doc) - {"hue", "saturation", "value"}}
        if unknown:
            raise ValueError(f"unknown target detector settings {sorted(unknown)}")
        hsv = HsvRange(**{k: tuple(int(x) for x in v) for k, v in hsv_doc.items()})
        return cls(hsv=hsv, **{k: float(v) if k == "max_second_blob_ratio" else int(v) for k, v in doc.items()})


@dataclass(frozen=True)
class TargetDetection:
    """Result of one detection; ``found`` False carries the reason instead of a centroid."""

    found: bool
    centroid_px: np.ndarray | None = None  # (2,) raw image pixels, OpenCV convention
    area_px: int = 0
    bbox: tuple[int, int, int, int] | None = None  # x, y, width, height
    candidates: int = 0  # blobs within the area limits
    reason: str = ""


class TargetDetector:
    """Find the largest blob of the target colour in an RGB frame."""

    def __init__(self, config: TargetDetectorConfig | None = None) -> None:
        self.config = config or TargetDetectorConfig()
        c = self.config
        self._open = (
            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (c.open_kernel_px,) * 2)
            if c.open_kernel_px
            else None
        )
        self._close = (
            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (c.close_kernel_px,) * 2)
            if c.close_kernel_px
            else None
        )

    def mask(self, image: np.ndarray) -> np.ndarray:
        """Cleaned binary mask (uint8 0/255) of target-coloured pixels."""
        rgb = check_rgb_image(image, "target detector input")
        mask = self.config.hsv.mask(cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV))
        if self._open is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, self._open)
        if self._close is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self._close)
        return mask

    def detect(self, image: np.ndarray) -> TargetDetection:
        mask = self.mask(image)
        count, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if count <= 1:
            return TargetDetection(False, reason="no pixels of the target colour")
        areas = stats[1:, cv2.CC_STAT_AREA]
        within = np.flatnonzero((areas >= self.config.min_area_px) & (areas <= self.config.max_area_px))
        if within.size == 0:
            return TargetDetection(
                False,
                reason=f"{count - 1} coloured blobs, none with an area in "
                f"[{self.config.min_area_px}, {self.config.max_area_px}] px "
                f"(largest {int(areas.max())} px)",
            )
        order = within[np.argsort(areas[within])[::-1]]
        best = order[0] + 1
        x, y, w, h = (int(v) for v in stats[best, :4])
        found = TargetDetection(
            True,
            centroid_px=np.asarray(centroids[best], dtype=np.float64),
            area_px=int(stats[best, cv2.CC_STAT_AREA]),
            bbox=(x, y, w, h),
            candidates=int(within.size),
        )
        c = self.config
        if order.size > 1 and areas[order[1]] >= c.max_second_blob_ratio * areas[order[0]]:
            second = order[1] + 1
            return refused(found, f"two cube-sized blobs of the target colour ({int(areas[order[0]])} px at "
                           f"{_at(centroids[best])} and {int(areas[order[1]])} px at {_at(centroids[second])}): "
                           "another red object in view? remove it or narrow the colour thresholds")
        height, width = mask.shape[:2]
        m = c.edge_margin_px
        if m and (x < m or y < m or x + w > width - m or y + h > height - m):
            return refused(found, f"the target's blob at {_at(centroids[best])} touches the image edge: cut off, "
                           "its centre is not the cube's (keep the cube inside the view)")
        return found


def _at(centroid) -> str:
    return f"({centroid[0]:.0f}, {centroid[1]:.0f}) px"


def refused(detection: TargetDetection, reason: str) -> TargetDetection:
    """The same blob, refused: not found, with the reason (centroid and bbox kept for the debug image)."""
    return TargetDetection(False, detection.centroid_px, detection.area_px, detection.bbox, detection.candidates,
                           reason=reason)


@dataclass(frozen=True)
class TargetLocation:
    """A detection with its 3-D point (robot frame, mm), or not found with the reason."""

    found: bool
    point_mm: np.ndarray | None
    detection: TargetDetection

    @property
    def reason(self) -> str:
        return self.detection.reason


@dataclass(frozen=True)
class TargetLocator:
    """Detect the target in one camera and lift its centroid to 3-D at a known height.

    ``blob_height_mm``: height whose image the centroid is (the cube centre, see the module notes).
    ``target_height_mm``: height of the reported point (the cube centre, which the reward uses).
    """

    model: ProjectiveCameraModel
    blob_height_mm: float
    target_height_mm: float
    detector: TargetDetector = field(default_factory=TargetDetector)

    @classmethod
    def for_cube(
        cls,
        model: ProjectiveCameraModel,
        table_height_mm: float,
        cube_size_mm: float,
        detector: TargetDetector | None = None,
    ) -> TargetLocator:
        """Cube resting on the table: the silhouette centroid is the image of the cube centre."""
        centre_z = table_height_mm + cube_size_mm / 2.0
        return cls(model, centre_z, centre_z, detector or TargetDetector())

    def locate(self, image: np.ndarray) -> TargetLocation:
        detection = self.detector.detect(image)
        if not detection.found:
            return TargetLocation(False, None, detection)
        point = self.model.back_project_at_height(detection.centroid_px, self.blob_height_mm)
        if not np.all(np.isfinite(point)):
            failed = TargetDetection(
                False,
                detection.centroid_px,
                detection.area_px,
                detection.bbox,
                detection.candidates,
                reason="the blob's viewing ray does not meet the "
                f"plane z = {self.blob_height_mm} mm in front of the camera",
            )
            return TargetLocation(False, None, failed)
        point = np.array([point[0], point[1], self.target_height_mm])
        return TargetLocation(True, point, detection)
