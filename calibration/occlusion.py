"""The part of a camera's image the arm may be covering: its links (a polyline in robot mm, from the arm's own
kinematics) drawn through the calibrated map as tubes of a given radius. A cube blob that touches it may be
partly hidden, its centroid pulled off by millimetres: the tracker holds its estimate instead."""

from __future__ import annotations

import cv2
import numpy as np

from calibration.camera_model import ProjectiveCameraModel

_STEP_MM = 5.0  # the links are sampled this finely


def arm_mask(model: ProjectiveCameraModel, links_mm: np.ndarray, radius_mm: float,
             image_size: tuple[int, int]) -> np.ndarray:
    """uint8 mask (255: the arm may be there) of ``image_size`` (width, height)."""
    width, height = image_size
    mask = np.zeros((height, width), np.uint8)
    links = np.asarray(links_mm, dtype=float).reshape(-1, 3)
    points = [links[0]]
    for a, b in zip(links[:-1], links[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / _STEP_MM)))
        points.extend(a + (b - a) * t for t in np.linspace(0.0, 1.0, n + 1)[1:])
    points = np.asarray(points)
    centres = model.project(points)
    # The tube's radius in pixels at each point: the largest image of a radius-long offset along the axes.
    offsets = [model.project(points + radius_mm * axis) for axis in np.eye(3)]
    radii = np.max([np.linalg.norm(o - centres, axis=1) for o in offsets], axis=0)
    for (u, v), r in zip(centres, radii, strict=True):
        if np.isfinite(u) and np.isfinite(v) and np.isfinite(r) and -r <= u < width + r and -r <= v < height + r:
            cv2.circle(mask, (int(round(u)), int(round(v))), max(1, int(np.ceil(r))), 255, -1)
    return mask


def box_touches(mask: np.ndarray, bbox: tuple[int, int, int, int], margin_px: int = 2) -> bool:
    """Whether the mask has any pixel inside the box (x, y, w, h) grown by ``margin_px``."""
    x, y, w, h = bbox
    height, width = mask.shape[:2]
    x0, y0 = max(0, x - margin_px), max(0, y - margin_px)
    x1, y1 = min(width, x + w + margin_px), min(height, y + h + margin_px)
    return x1 > x0 and y1 > y0 and bool(mask[y0:y1, x0:x1].any())
