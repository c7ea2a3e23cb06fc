"""What makes the twin look like the real webcams and the real uArm (``TwinConfig(realism=RealismConfig())``).

Figures follow /work/shared/reference/real_cameras_and_arm_accuracy.md: radial distortion of an ordinary
webcam lens (and the same model in the camera's ground truth), sensor noise, exposure and white-balance
variation per frame, a frame latency with jitter and motion blur over the exposure, an arm whose reported
position differs from its true one by a per-run bias, per-move noise and backlash, firmware-like
acceleration, random lighting and cube hue. Every draw comes from the twin's seeded generator.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import cv2
import numpy as np

from calibration.camera_model import LensDistortion


@dataclass(frozen=True)
class RealismConfig:
    k1: tuple[float, float] = (-0.30, -0.10)  # drawn per camera (normalised by the native focal length)
    k2: tuple[float, float] = (0.0, 0.08)
    noise_sigma: float = 2.5  # Gaussian sensor noise, 8-bit levels
    exposure_jitter: float = 0.05  # +- relative brightness, per frame
    white_balance_jitter: float = 0.03  # +- relative gain per colour channel, per frame
    # Delay from the middle of the exposure (the moment the frame shows) to delivery, drawn per camera: what
    # the camera node's latency_s subtracts and `sslrl doctor --latency` measures.
    latency_s: tuple[float, float] = (0.05, 0.13)
    latency_jitter_s: float = 0.01
    exposure_time_s: float = 0.02  # motion blur window
    blur_samples: int = 3
    arm_bias_mm: float = 1.0  # per-run error of the reported position, per axis (sigma)
    arm_noise_mm: float = 0.6  # per-move error, per axis (sigma)
    backlash_mm: float = 0.3  # the link lags the motor by this much in the direction of the last move
    acceleration_mm_s2: float = 800.0  # trapezoidal speed profile of the firmware's planner
    light_scale: tuple[float, float] = (0.75, 1.25)
    cube_hue_deg: float = 8.0  # +- hue of the cube

    def __post_init__(self) -> None:
        if self.blur_samples < 1 or self.acceleration_mm_s2 <= 0 or self.noise_sigma < 0:
            raise ValueError("realism: blur_samples >= 1, acceleration_mm_s2 > 0 and noise_sigma >= 0 required")
        if not 0 <= self.latency_s[0] <= self.latency_s[1] <= 1.0:
            raise ValueError(f"realism: latency_s must be 0 <= low <= high <= 1 s, got {self.latency_s}")


def move_duration_s(distance_mm: float, speed_mm_per_s: float, acceleration_mm_s2: float) -> float:
    """Trapezoidal profile: accelerate, cruise, decelerate (a triangle when the move is short)."""
    if distance_mm <= 0:
        return 0.0
    ramp = speed_mm_per_s**2 / acceleration_mm_s2  # distance to reach speed and stop again
    if distance_mm < ramp:
        return 2.0 * float(np.sqrt(distance_mm / acceleration_mm_s2))
    return distance_mm / speed_mm_per_s + speed_mm_per_s / acceleration_mm_s2


def shifted_hue_rgba(rgba: np.ndarray, degrees: float) -> np.ndarray:
    r, g, b = (float(c) for c in rgba[:3])
    h, s, v = colorsys.rgb_to_hsv(r, g, b)
    out = np.asarray(rgba, float).copy()
    out[:3] = colorsys.hsv_to_rgb((h + degrees / 360.0) % 1.0, s, v)
    return out


class ArmReportError:
    """The difference between the position the arm reports and where its tool really is."""

    def __init__(self, config: RealismConfig, rng: np.random.Generator) -> None:
        self.config, self.rng = config, rng
        self.bias = rng.normal(0.0, config.arm_bias_mm, 3)
        self.move_noise = np.zeros(3)
        self.last_direction = np.zeros(3)

    def on_move(self, start_mm: np.ndarray, target_mm: np.ndarray) -> None:
        delta = np.asarray(target_mm, float) - np.asarray(start_mm, float)
        if np.linalg.norm(delta) < 1e-6:
            return
        self.move_noise = self.rng.normal(0.0, self.config.arm_noise_mm, 3)
        self.last_direction = np.sign(np.where(np.abs(delta) > 0.5, delta, 0.0))

    def error_mm(self) -> np.ndarray:
        """reported - true."""
        return self.bias + self.move_noise + self.config.backlash_mm * self.last_direction


class CameraRealism:
    """Post-processing of one camera's pinhole rendering into what a webcam delivers."""

    def __init__(self, config: RealismConfig, rng: np.random.Generator, native_matrix: np.ndarray) -> None:
        self.config, self.rng = config, rng
        self.native_matrix = np.asarray(native_matrix, float)
        self.dist_coeffs = np.array([rng.uniform(*config.k1), rng.uniform(*config.k2), 0.0, 0.0, 0.0])
        self.latency_s = float(rng.uniform(*config.latency_s))
        self._maps: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def lens(self, camera_matrix: np.ndarray) -> LensDistortion:
        return LensDistortion(camera_matrix, self.dist_coeffs)

    def frame_delay_s(self) -> float:
        """How long ago (simulated time) the middle of the exposure of the frame delivered now was."""
        jitter = self.rng.uniform(-self.config.latency_jitter_s, self.config.latency_jitter_s)
        return max(0.0, self.latency_s + jitter)

    def max_frame_age_s(self) -> float:
        """The oldest moment a frame delivered now may show: latency, its jitter and the first half of the
        exposure. A routine that changed the scene waits this long before it believes a frame."""
        return self.latency_s + self.config.latency_jitter_s + 0.5 * self.config.exposure_time_s

    def sample_offsets_s(self) -> np.ndarray:
        """Times within the exposure, relative to its middle (so the blurred frame shows the arm then)."""
        n, half = self.config.blur_samples, 0.5 * self.config.exposure_time_s
        return np.linspace(-half, half, n) if n > 1 else np.zeros(1)

    def process(self, image: np.ndarray, camera_matrix: np.ndarray) -> np.ndarray:
        """Distort, vary exposure and white balance, add noise; uint8 RGB in and out."""
        h, w = image.shape[:2]
        maps = self._maps.get((w, h))
        if maps is None:
            maps = self.lens(camera_matrix).raw_to_ideal_maps(w, h)
            self._maps[(w, h)] = maps
        raw = cv2.remap(image, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        c = self.config
        gain = (1.0 + self.rng.uniform(-c.exposure_jitter, c.exposure_jitter)) * (
            1.0 + self.rng.uniform(-c.white_balance_jitter, c.white_balance_jitter, 3)
        )
        out = raw.astype(np.float32) * gain.astype(np.float32)
        if c.noise_sigma > 0:
            out += self.rng.normal(0.0, c.noise_sigma, out.shape).astype(np.float32)
        return np.clip(out + 0.5, 0, 255).astype(np.uint8)
