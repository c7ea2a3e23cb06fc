"""What makes the twin look like the real webcams and the real uArm (``TwinConfig(realism=RealismConfig())``).

Figures follow /work/shared/reference/real_cameras_and_arm_accuracy.md: radial distortion of an ordinary
webcam lens (and the same model in the camera's ground truth), sensor noise, exposure and white-balance
variation per frame, a frame latency with jitter and motion blur over the exposure, an arm whose reported
position differs from its true one by a per-run bias, per-move noise and backlash, firmware-like
acceleration, random lighting and cube hue. Every draw comes from the twin's seeded generator.

``RealismConfig.webcam()`` adds what a USB webcam streaming MJPG does to a frame, each effect a parameter (0 /
False: off, the default, so the basic profile's frames and figures stay as they were): lens blur, a Bayer
mosaic demosaiced, signal-dependent (shot) noise, vignetting, auto-exposure that chases a target brightness and
drifts, mains flicker as rolling-shutter bands, JPEG blocking (``cv2.imencode``) and dropped frames (the twin
node skips them). Their draws come from a generator of their own, so turning them on leaves the other draws of a
seed (lens, latency, arm error, light) unchanged.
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
    # The webcam effects (RealismConfig.webcam()); off by default.
    lens_blur_sigma_px: float = 0.0  # Gaussian blur of an imperfect, slightly defocused lens
    demosaic: bool = False  # the sensor sees one colour per pixel (Bayer RGGB); OpenCV demosaics it
    shot_noise_gain: float = 0.0  # noise variance grows with the signal: sigma^2 = noise_sigma^2 + gain * level
    vignetting: float = 0.0  # brightness lost at the image corners (0.3: corners at 70 %)
    auto_exposure_target: float = 0.0  # mean brightness (0..1) the camera's auto-exposure chases (0: off)
    auto_exposure_rate: float = 0.3  # fraction of the way to the target gain per frame
    auto_exposure_drift: float = 0.0  # per-frame random walk of the gain (relative sigma)
    flicker_amplitude: float = 0.0  # relative brightness swing of lamps on the mains (100 Hz at 50 Hz mains)
    flicker_hz: float = 100.0
    readout_s: float = 0.03  # rolling shutter: the rows are exposed one after another over this time (flicker bands)
    jpeg_quality: int = 0  # MJPG: each frame JPEG-compressed at this quality (0: raw)
    drop_rate: float = 0.0  # fraction of frames the camera drops (the twin node publishes nothing for them)

    @classmethod
    def webcam(cls, **overrides) -> RealismConfig:
        """A 640x480 USB webcam streaming MJPG under room lights (reference notes: real_cameras_and_arm_accuracy):
        a soft lens, Bayer demosaicing, shot noise, 25 % vignetting, auto-exposure, 100 Hz flicker bands, JPEG
        quality 75, 2 % dropped frames."""
        webcam = dict(lens_blur_sigma_px=0.8, demosaic=True, shot_noise_gain=0.6, noise_sigma=1.5, vignetting=0.25,
                      auto_exposure_target=0.42, auto_exposure_drift=0.01, flicker_amplitude=0.04, jpeg_quality=75,
                      drop_rate=0.02)
        return cls(**(webcam | overrides))

    @property
    def webcam_effects(self) -> bool:
        return bool(self.lens_blur_sigma_px or self.demosaic or self.shot_noise_gain or self.vignetting
                    or self.auto_exposure_target or self.flicker_amplitude or self.jpeg_quality or self.drop_rate)

    def __post_init__(self) -> None:
        if self.blur_samples < 1 or self.acceleration_mm_s2 <= 0 or self.noise_sigma < 0:
            raise ValueError("realism: blur_samples >= 1, acceleration_mm_s2 > 0 and noise_sigma >= 0 required")
        if not 0 <= self.latency_s[0] <= self.latency_s[1] <= 1.0:
            raise ValueError(f"realism: latency_s must be 0 <= low <= high <= 1 s, got {self.latency_s}")
        if not (0 <= self.jpeg_quality <= 100 and 0 <= self.drop_rate < 1 and 0 <= self.vignetting < 1
                and 0 <= self.auto_exposure_target < 1 and self.lens_blur_sigma_px >= 0 and self.shot_noise_gain >= 0):
            raise ValueError("realism: jpeg_quality in 0..100, drop_rate, vignetting and auto_exposure_target in "
                             "[0, 1), lens_blur_sigma_px and shot_noise_gain >= 0 required")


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

    def __init__(self, config: RealismConfig, rng: np.random.Generator, native_matrix: np.ndarray,
                 effects_rng: np.random.Generator | None = None) -> None:
        self.config, self.rng = config, rng
        self.native_matrix = np.asarray(native_matrix, float)
        self.dist_coeffs = np.array([rng.uniform(*config.k1), rng.uniform(*config.k2), 0.0, 0.0, 0.0])
        self.latency_s = float(rng.uniform(*config.latency_s))
        self._maps: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self.effects_rng = effects_rng if effects_rng is not None else np.random.default_rng(0)
        self._exposure_gain = 1.0  # the auto-exposure's state
        self._vignette: dict[tuple[int, int], np.ndarray] = {}
        self.flicker_phase = float(self.effects_rng.uniform(0.0, 2.0 * np.pi))

    def drops_frame(self) -> bool:
        """Whether the camera drops the frame due now (a webcam under load: USB bandwidth, the driver's queue)."""
        return self.config.drop_rate > 0 and bool(self.effects_rng.random() < self.config.drop_rate)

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

    def process(self, image: np.ndarray, camera_matrix: np.ndarray, time_s: float = 0.0) -> np.ndarray:
        """Distort, vary exposure and white balance, add noise (and the webcam effects, exposed at ``time_s``);
        uint8 RGB in and out."""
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
        if c.webcam_effects:
            return self._webcam(out, time_s)
        if c.noise_sigma > 0:
            out += self.rng.normal(0.0, c.noise_sigma, out.shape).astype(np.float32)
        return np.clip(out + 0.5, 0, 255).astype(np.uint8)

    def _webcam(self, out: np.ndarray, time_s: float) -> np.ndarray:
        """The optics, the sensor and the USB stream of a webcam, in that order, on a float RGB frame."""
        c, rng = self.config, self.effects_rng
        h, w = out.shape[:2]
        if c.lens_blur_sigma_px > 0:
            out = cv2.GaussianBlur(out, (0, 0), c.lens_blur_sigma_px)
        if c.vignetting > 0:
            falloff = self._vignette.get((w, h))
            if falloff is None:
                y, x = np.mgrid[0:h, 0:w].astype(np.float32)
                r2 = ((x - (w - 1) / 2) ** 2 + (y - (h - 1) / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
                falloff = (1.0 - c.vignetting * r2)[..., None].astype(np.float32)
                self._vignette[(w, h)] = falloff
            out = out * falloff
        if c.auto_exposure_target > 0:
            # The camera meters the frame it sees and moves its exposure part of the way to the target, drifting.
            metered = float(out.mean()) / 255.0 * self._exposure_gain
            wanted = self._exposure_gain * c.auto_exposure_target / max(metered, 1e-3)
            self._exposure_gain += c.auto_exposure_rate * (wanted - self._exposure_gain)
            self._exposure_gain *= float(np.exp(rng.normal(0.0, c.auto_exposure_drift)))
            out = out * np.float32(self._exposure_gain)
        if c.flicker_amplitude > 0:
            rows = time_s + np.arange(h, dtype=np.float64) / h * c.readout_s  # each row exposed a little later
            band = 1.0 + c.flicker_amplitude * np.sin(2.0 * np.pi * c.flicker_hz * rows + self.flicker_phase)
            out = out * band.astype(np.float32)[:, None, None]
        if c.demosaic:
            mosaic = np.empty((h, w), np.float32)  # RGGB: R at even rows / columns, B at odd, G between
            mosaic[0::2, 0::2], mosaic[0::2, 1::2] = out[0::2, 0::2, 0], out[0::2, 1::2, 1]
            mosaic[1::2, 0::2], mosaic[1::2, 1::2] = out[1::2, 0::2, 1], out[1::2, 1::2, 2]
            out = mosaic
        level = np.clip(out, 0.0, 255.0)
        sigma = np.sqrt(c.noise_sigma**2 + c.shot_noise_gain * level)
        out = np.clip(level + rng.standard_normal(level.shape).astype(np.float32) * sigma + 0.5, 0, 255).astype(
            np.uint8)
        if c.demosaic:
            out = cv2.cvtColor(out, cv2.COLOR_BayerRGGB2RGB)
        if c.jpeg_quality > 0:
            ok, data = cv2.imencode(".jpg", cv2.cvtColor(out, cv2.COLOR_RGB2BGR),
                                    [cv2.IMWRITE_JPEG_QUALITY, int(c.jpeg_quality)])
            assert ok, "OpenCV could not encode a JPEG"
            out = cv2.cvtColor(cv2.imdecode(data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        return out
