"""Typed configuration of the twin: scene, cameras, motion limits and sim-to-real randomisation."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim_twin.realism import RealismConfig
from uarm.kinematics import FIRMWARE_DIALECTS, ArmGeometry

NATIVE_WIDTH = 640
NATIVE_HEIGHT = 480


@dataclass(frozen=True)
class CameraConfig:
    """A fixed camera looking from `eye_mm` at `target_mm` (robot frame), pinhole at native 640x480."""

    eye_mm: tuple[float, float, float]
    target_mm: tuple[float, float, float]
    fovy_deg: float
    # Direction that appears as "up" in the image; must not be parallel to the viewing direction.
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class RandomizationConfig:
    """Ranges for sim-to-real studies; each draw comes from the twin's seeded generator."""

    light_scale: tuple[float, float] = (0.7, 1.3)
    colour_jitter: float = 0.08  # +- on each RGB channel of table, arm and cube
    camera_position_mm: float = 10.0  # +- on each axis of each camera eye
    camera_target_mm: float = 10.0
    fovy_deg: float = 1.0


@dataclass(frozen=True)
class TwinConfig:
    """Everything that shapes one twin. Units are the firmware's millimetres."""

    firmware: str = "3.x"  # whose reachability rules `move_to` enforces
    geometry: ArmGeometry = field(default_factory=ArmGeometry)
    cube_size_mm: float = 25.0
    cube_rgba: tuple[float, float, float, float] = (0.85, 0.08, 0.08, 1.0)
    cube_density_kg_m3: float = 500.0  # a light plastic or wooden block, ~8 g at 25 mm
    table_height_mm: float = 0.0  # z of the table top in the robot frame (the base stands on it)
    table_rgba: tuple[float, float, float, float] = (0.62, 0.6, 0.56, 1.0)
    tag_side_mm: float = 50.0  # printed tag including its one-bit white quiet zone
    timestep_s: float = 0.002
    control_period_steps: int = 5  # trajectory and suction are updated every 10 ms, like a servo loop
    max_speed_mm_per_s: float = 250.0
    fast_render: bool = False  # small shadow map, no multisampling (about 3x faster, < 1/255 change)
    top_camera: CameraConfig = CameraConfig(
        eye_mm=(230.0, 0.0, 800.0), target_mm=(230.0, 0.0, 0.0), fovy_deg=34.0, up=(1.0, 0.0, 0.0)
    )
    front_camera: CameraConfig = CameraConfig(
        eye_mm=(640.0, -260.0, 300.0), target_mm=(220.0, 0.0, 40.0), fovy_deg=42.0
    )
    randomization: RandomizationConfig | None = None
    # Webcam and arm imperfections (lens distortion, noise, latency, blur, arm report error...); None: ideal.
    realism: RealismConfig | None = None

    def __post_init__(self) -> None:
        if self.firmware not in FIRMWARE_DIALECTS:
            raise ValueError(f"firmware must be one of {FIRMWARE_DIALECTS}, got {self.firmware!r}")
        if not 5.0 <= self.cube_size_mm <= 80.0:
            raise ValueError(f"cube_size_mm must be in [5, 80], got {self.cube_size_mm}")
        if self.timestep_s <= 0 or self.control_period_steps < 1:
            raise ValueError("timestep_s must be > 0 and control_period_steps >= 1")
        if self.max_speed_mm_per_s <= 0:
            raise ValueError("max_speed_mm_per_s must be > 0")


def look_at_xyaxes(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """MuJoCo camera `xyaxes` (image right, image up) for a camera at eye looking at target."""
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, float))
    norm = np.linalg.norm(right)
    if norm < 1e-6:
        raise ValueError(f"camera up {up} is parallel to its viewing direction")
    right /= norm
    image_up = np.cross(right, forward)
    return np.concatenate([right, image_up])
