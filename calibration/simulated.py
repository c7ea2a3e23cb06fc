"""Point-level camera and arm simulation for deriving and testing the quality gates (no rendering).

A ``SimulatedCamera`` is a pinhole with OpenCV distortion at a pose in the robot frame; ``simulate_samples``
turns tag positions into (reported robot point, raw pixel) pairs with an arm that misreports its position
and a detector with pixel noise: exactly what ``fit_camera_calibration`` sees on hardware, minus rendering.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from calibration.camera_model import LensDistortion
from calibration.routine import CameraSamples


@dataclass(frozen=True)
class SimulatedCamera:
    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    rotation: np.ndarray  # rows: camera x (right), y (down), z (forward) in robot coordinates
    centre_mm: np.ndarray
    width: int = 640
    height: int = 480

    @classmethod
    def looking_at(
        cls,
        eye_mm: tuple[float, float, float],
        target_mm: tuple[float, float, float],
        up: tuple[float, float, float],
        diagonal_fov_deg: float,
        dist_coeffs: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0),
        width: int = 640,
        height: int = 480,
    ) -> SimulatedCamera:
        eye, target = np.asarray(eye_mm, float), np.asarray(target_mm, float)
        forward = (target - eye) / np.linalg.norm(target - eye)
        right = np.cross(forward, np.asarray(up, float))
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        focal = np.hypot(width, height) / 2 / np.tan(np.radians(diagonal_fov_deg) / 2)
        k = np.array([[focal, 0, (width - 1) / 2], [0, focal, (height - 1) / 2], [0, 0, 1]])
        return cls(k, np.asarray(dist_coeffs, float), np.vstack([right, down, forward]), eye, width, height)

    @property
    def lens(self) -> LensDistortion:
        return LensDistortion(self.camera_matrix, self.dist_coeffs)

    def project(self, points_mm: np.ndarray) -> np.ndarray:
        """Robot points (N, 3) -> raw (distorted) pixels (N, 2)."""
        pts = np.asarray(points_mm, float).reshape(-1, 3)
        rvec, _ = cv2.Rodrigues(self.rotation)
        tvec = -self.rotation @ self.centre_mm
        px, _ = cv2.projectPoints(pts, rvec, tvec, self.camera_matrix, self.dist_coeffs)
        return px.reshape(-1, 2)

    def in_view(self, pixels: np.ndarray, margin_px: float = 10.0) -> np.ndarray:
        u, v = pixels[:, 0], pixels[:, 1]
        inside_u = (u >= margin_px) & (u <= self.width - 1 - margin_px)
        return inside_u & (v >= margin_px) & (v <= self.height - 1 - margin_px)


def simulate_samples(
    camera: SimulatedCamera,
    tag_points_mm: np.ndarray,
    rng: np.random.Generator,
    arm_sigma_mm: float = 0.0,
    pixel_sigma: float = 0.0,
    name: str = "top",
) -> tuple[CameraSamples, np.ndarray]:
    """(samples with reported points and noisy pixels, true points of the kept samples).

    The arm's reported position is the true one plus Gaussian error of ``arm_sigma_mm`` per axis; tags that
    project outside the image are missed poses, as on hardware.
    """
    true = np.asarray(tag_points_mm, float).reshape(-1, 3)
    reported = true + rng.normal(0.0, arm_sigma_mm, true.shape)
    exact = camera.project(true)
    seen = camera.in_view(exact)
    pixels = exact + rng.normal(0.0, pixel_sigma, exact.shape)
    samples = CameraSamples(
        name, (camera.width, camera.height), list(reported[seen]), list(pixels[seen]), missed_poses=int((~seen).sum())
    )
    return samples, true[seen]


def twin_like_top_camera(dist_coeffs: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)) -> SimulatedCamera:
    """The twin's top camera: 800 mm above the workspace centre, 34 deg vertical field of view."""
    return SimulatedCamera.looking_at((230.0, 0.0, 800.0), (230.0, 0.0, 0.0), (1.0, 0.0, 0.0), 41.7, dist_coeffs)


def webcam_top_camera(k1: float = -0.3) -> SimulatedCamera:
    """An ordinary wide webcam 450 mm above the workspace centre, 75 deg diagonal field of view."""
    return SimulatedCamera.looking_at((230.0, 0.0, 450.0), (230.0, 0.0, 0.0), (1.0, 0.0, 0.0), 75.0, (k1, 0, 0, 0, 0))


def webcam_front_camera(k1: float = -0.3) -> SimulatedCamera:
    """The same webcam in front of the arm, above the table, looking back and down at the workspace."""
    return SimulatedCamera.looking_at(
        (560.0, -150.0, 380.0), (220.0, 0.0, 60.0), (0.0, 0.0, 1.0), 75.0, (k1, 0, 0, 0, 0)
    )
