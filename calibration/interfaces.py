"""The small interfaces the calibration routine talks to, so the twin and the ROS driver can both serve it.

Duck typing only: nothing here imports the twin or ROS. ``UArmTwin`` satisfies ``Arm`` as it is; the ROS
side wraps its driver client and camera subscriptions in objects with the same two or one methods.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Arm(Protocol):
    """An arm that moves its tool point to robot coordinates (mm) and reports where it actually is."""

    def move_to(self, xyz_mm: np.ndarray) -> None:
        """Move and return when the arm has stopped; raise ValueError for an unreachable target."""
        ...

    def position_mm(self) -> np.ndarray:
        """Measured tool-point position (3,), robot frame, mm."""
        ...


@runtime_checkable
class CameraSource(Protocol):
    """A camera that returns a fresh frame, HxWx3 uint8 RGB, taken after the call started."""

    def grab(self) -> np.ndarray: ...


class CallableCamera:
    """Adapt a zero-argument function returning a frame to ``CameraSource``."""

    def __init__(self, grab_fn: Callable[[], np.ndarray]) -> None:
        self._grab_fn = grab_fn

    def grab(self) -> np.ndarray:
        return self._grab_fn()


class TwinCamera:
    """One of the twin's cameras as a ``CameraSource`` (anything with ``render(camera, width, height)``)."""

    def __init__(self, twin: Any, camera: str, width: int = 640, height: int = 480) -> None:
        names = getattr(twin, "camera_names", None)
        if names is not None and camera not in names:
            raise ValueError(f"the twin has no camera {camera!r}; it has {list(names)}")
        self.twin, self.camera, self.width, self.height = twin, camera, width, height

    def grab(self) -> np.ndarray:
        return self.twin.render(self.camera, width=self.width, height=self.height)


def as_camera_source(camera: CameraSource | Callable[[], np.ndarray]) -> CameraSource:
    """Accept either an object with ``grab()`` or a plain function."""
    if isinstance(camera, CameraSource):
        return camera
    if callable(camera):
        return CallableCamera(camera)
    raise TypeError(f"a camera must have grab() or be callable, got {type(camera).__name__}")


TwinFactory = Callable[..., tuple[Any, int, np.ndarray]]
"""``(fast_render, realistic, seed, webcam=False) -> (twin, its AprilTag id, the tag's offset from the tool tip in
mm)``: how the
caller (``sslrl``, with ``sim_twin.calibration_twin``) gives this package a twin without it importing one."""
