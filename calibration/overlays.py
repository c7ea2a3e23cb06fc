"""Annotated debug images (no ROS): the detected cube, the projected move box, distance and reward, AprilTags.

Every function takes an HxWx3 uint8 RGB image and returns an annotated copy; the input is never changed.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from calibration.camera_model import ProjectiveCameraModel
from calibration.tags import TagDetection
from calibration.target import TargetDetection

BBOX_COLOUR = (0, 255, 0)  # the cube's bounding box and centroid
BOX_COLOUR = (0, 200, 255)  # the move box's edges
TAG_COLOUR = (255, 0, 255)  # the tag's border and centre
TEXT_COLOUR = (255, 255, 255)
BANNER_COLOUR = (0, 0, 0)
BANNER_HEIGHT_PX = 22
# The 12 edges of a box whose corners are indexed by bits (x, y, z) of 0..7.
_EDGES = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]


def box_corners_mm(box_min_mm: Sequence[float], box_max_mm: Sequence[float]) -> np.ndarray:
    """(8, 3) corners; corner i takes max on axis k when bit k of i is set."""
    lo, hi = np.asarray(box_min_mm, float), np.asarray(box_max_mm, float)
    return np.array([[hi[k] if i >> k & 1 else lo[k] for k in range(3)] for i in range(8)])


def project_box(model: ProjectiveCameraModel, box_min_mm, box_max_mm) -> np.ndarray:
    """(8, 2) pixels of the box's corners (robot-frame mm) through a camera map."""
    return np.asarray(model.project(box_corners_mm(box_min_mm, box_max_mm)), float).reshape(8, 2)


def draw_box(image: np.ndarray, corners_px: np.ndarray, colour=BOX_COLOUR, thickness: int = 2) -> np.ndarray:
    out = np.ascontiguousarray(image).copy()
    pts = np.round(np.asarray(corners_px, float)).astype(int)
    for a, b in _EDGES:
        cv2.line(out, tuple(int(v) for v in pts[a]), tuple(int(v) for v in pts[b]), colour, thickness, cv2.LINE_8)
    return out


def draw_banner(image: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """Text lines on black bands along the top edge."""
    out = np.ascontiguousarray(image).copy()
    for i, text in enumerate(lines):
        top = i * BANNER_HEIGHT_PX
        cv2.rectangle(out, (0, top), (out.shape[1] - 1, top + BANNER_HEIGHT_PX - 1), BANNER_COLOUR, -1)
        cv2.putText(out, text, (4, top + BANNER_HEIGHT_PX - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.5, TEXT_COLOUR, 1,
                    cv2.LINE_AA)
    return out


def draw_target(image: np.ndarray, detection: TargetDetection | None, box_px: np.ndarray | None = None,
                distance_mm: float | None = None, reward: float | None = None,
                success: bool | None = None) -> np.ndarray:
    """The cube's bbox and centroid, the projected move box, and a banner with distance and reward."""
    out = np.ascontiguousarray(image).copy()
    if box_px is not None:
        out = draw_box(out, box_px)
    if detection is not None and detection.found and detection.bbox is not None:
        x, y, w, h = (int(v) for v in detection.bbox)
        cv2.rectangle(out, (x, y), (x + w - 1, y + h - 1), BBOX_COLOUR, 2)
        cx, cy = (int(round(v)) for v in detection.centroid_px)
        cv2.drawMarker(out, (cx, cy), BBOX_COLOUR, cv2.MARKER_CROSS, 12, 2)
        cube = f"cube at ({cx}, {cy}) px, {detection.area_px} px2"
    else:
        cube = "no cube" + (f": {detection.reason}" if detection is not None and detection.reason else "")
    distance = "distance -" if distance_mm is None or not np.isfinite(distance_mm) else f"distance {distance_mm:.1f} mm"
    score = "reward -" if reward is None else f"reward {reward:g}" + (" SUCCESS" if success else "")
    return draw_banner(out, [cube, f"{distance}  {score}"])


def draw_tag(image: np.ndarray, tag: TagDetection | None, label: str = "") -> np.ndarray:
    """The tag's border and centre with its id, or a banner saying none was found."""
    out = np.ascontiguousarray(image).copy()
    if tag is None:
        return draw_banner(out, [f"no tag {label}".strip()])
    corners = np.round(np.asarray(tag.corners_px, float)).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(out, [corners], True, TAG_COLOUR, 2, cv2.LINE_8)
    cx, cy = (int(round(v)) for v in tag.center_px)
    cv2.drawMarker(out, (cx, cy), TAG_COLOUR, cv2.MARKER_CROSS, 10, 2)
    return draw_banner(out, [f"tag {tag.tag_id} at ({cx}, {cy}) px, margin {tag.decision_margin:.0f} {label}".strip()])
