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


def render_board_view(
    board_image: np.ndarray,
    pixels_per_mm: float,
    camera_matrix: np.ndarray,
    dist_coeffs: np.ndarray,
    rvec: np.ndarray,
    tvec_mm: np.ndarray,
    size: tuple[int, int] = (640, 480),
    rng: np.random.Generator | None = None,
    noise_sigma: float = 2.0,
) -> np.ndarray:
    """RGB image of a flat board (its image at ``pixels_per_mm``, board frame z = 0) seen by a distorted camera.

    A pinhole rendering (homography of the board plane, at 2x for anti-aliasing) is remapped through the
    distortion and down-sampled, with a mild blur and Gaussian sensor noise.
    """
    scale = 2
    w, h = size
    k2 = np.diag([scale, scale, 1.0]) @ camera_matrix
    k2[0, 2] = (camera_matrix[0, 2] + 0.5) * scale - 0.5
    k2[1, 2] = (camera_matrix[1, 2] + 0.5) * scale - 0.5
    rotation, _ = cv2.Rodrigues(np.asarray(rvec, float))
    # Board pixel (c, r) -> board point ((c + 0.5) / s, (r + 0.5) / s, 0) mm.
    to_board = np.array([[1 / pixels_per_mm, 0, 0.5 / pixels_per_mm], [0, 1 / pixels_per_mm, 0.5 / pixels_per_mm],
                         [0, 0, 1]])
    homography = k2 @ np.column_stack([rotation[:, 0], rotation[:, 1], np.asarray(tvec_mm, float)]) @ to_board
    ideal = cv2.warpPerspective(board_image, homography, (w * scale, h * scale), flags=cv2.INTER_AREA,
                                borderValue=170)
    lens = LensDistortion(camera_matrix, dist_coeffs)
    map_x, map_y = _scaled_maps(lens, w, h, scale)
    raw = cv2.remap(ideal, map_x, map_y, cv2.INTER_LINEAR, borderValue=170)
    raw = cv2.resize(raw, (w, h), interpolation=cv2.INTER_AREA)
    raw = cv2.GaussianBlur(raw, (0, 0), 0.6).astype(np.float64)
    if rng is not None and noise_sigma > 0:
        raw = raw + rng.normal(0.0, noise_sigma, raw.shape)
    grey = np.clip(raw, 0, 255).astype(np.uint8)
    return cv2.cvtColor(grey, cv2.COLOR_GRAY2RGB)


_MAPS: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}


def _scaled_maps(lens: LensDistortion, w: int, h: int, scale: int) -> tuple[np.ndarray, np.ndarray]:
    """Maps at ``scale`` x resolution: raw sub-pixel -> ideal pixel in the ``scale`` x ideal image (cached:
    every view of one camera shares them)."""
    key = lens.camera_matrix.tobytes() + lens.dist_coeffs.tobytes() + np.array([w, h, scale]).tobytes()
    if key not in _MAPS:
        if len(_MAPS) > 8:
            _MAPS.clear()
        _MAPS[key] = _compute_scaled_maps(lens, w, h, scale)
    return _MAPS[key]


def _compute_scaled_maps(lens: LensDistortion, w: int, h: int, scale: int) -> tuple[np.ndarray, np.ndarray]:
    u, v = np.meshgrid((np.arange(w * scale) + 0.5) / scale - 0.5, (np.arange(h * scale) + 0.5) / scale - 0.5)
    ideal = lens.undistort_pixels(np.column_stack([u.ravel(), v.ravel()]))
    ideal = (ideal + 0.5) * scale - 0.5
    return (ideal[:, 0].reshape(h * scale, w * scale).astype(np.float32),
            ideal[:, 1].reshape(h * scale, w * scale).astype(np.float32))


def random_board_poses(
    rng: np.random.Generator, count: int, board_size_mm: tuple[float, float], distance_mm: tuple[float, float],
    camera_matrix: np.ndarray, size: tuple[int, int] = (640, 480),
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Board poses (rvec, tvec mm) that spread the board over the image, tilted up to 40 degrees."""
    poses = []
    w, h = size
    fx = camera_matrix[0, 0]
    while len(poses) < count:
        distance = rng.uniform(*distance_mm)
        tilt = np.radians(rng.uniform(-40, 40, 2))
        rotation, _ = cv2.Rodrigues(np.array([tilt[0], tilt[1], np.radians(rng.uniform(-20, 20))]))
        # Aim the board's centre at a random spot of the image (corners included).
        target = np.array([rng.uniform(0.15, 0.85) * w, rng.uniform(0.15, 0.85) * h])
        ray = np.array([(target[0] - camera_matrix[0, 2]) / fx, (target[1] - camera_matrix[1, 2]) / fx, 1.0])
        centre = ray * distance
        half = np.array([board_size_mm[0] / 2, board_size_mm[1] / 2, 0.0])
        tvec = centre - rotation @ half
        rvec, _ = cv2.Rodrigues(rotation)
        poses.append((rvec.reshape(3), tvec))
    return poses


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
