"""Hold the cube's position between detections, and say "no target" when a frame cannot be trusted.

The arm hides the cube from the top camera when it hovers above it, and a half-hidden blob would drag the
estimate. The cube does not move within an episode, so while the arm may be covering it the estimate is held:
the tool within ``occlusion_radius_mm`` (xy) of it, or, given the arm's links (``arm_links``: tool mm -> a
polyline, from the arm's kinematics), the links' image touching the cube's blob or the cube's last place. A frame
the detector refuses (two cube-sized blobs, a blob cut by the image edge) or that shows no cube where the arm
cannot be covering it drops the estimate: "no target", with the reason (``state.reason``), rather than a wrong
cube and a wrong reward."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from calibration.occlusion import arm_mask, box_touches
from calibration.reward import ReachReward, RewardResult
from calibration.target import TargetLocator

ARM_COVERING = "the arm may be covering the cube (its links' image touches the blob)"


@dataclass
class TrackedTarget:
    position_mm: np.ndarray | None = None
    updates: int = 0
    held: int = 0
    reason: str = "no frame seen yet"  # why there is no estimate (empty while there is one)
    covered: bool = False  # the last frame's estimate was held because the arm may be covering the cube


class TargetTracker:
    def __init__(self, locator: TargetLocator, reward: ReachReward, occlusion_radius_mm: float = 60.0,
                 arm_links: Callable[[np.ndarray], np.ndarray] | None = None, arm_radius_mm: float = 30.0,
                 cube_size_mm: float = 25.0) -> None:
        self.locator = locator
        self.reward = reward
        self.occlusion_radius_mm = occlusion_radius_mm
        self.arm_links, self.arm_radius_mm, self.cube_size_mm = arm_links, arm_radius_mm, cube_size_mm
        self.state = TrackedTarget()

    def _arm_mask(self, tool_mm: np.ndarray | None, image_size: tuple[int, int]) -> np.ndarray | None:
        if self.arm_links is None or tool_mm is None:
            return None
        try:
            links = self.arm_links(np.asarray(tool_mm, float))
        except ValueError:  # a pose the kinematics cannot place (UnreachableError): no mask, the radius rule holds
            return None
        return arm_mask(self.locator.model, links, self.arm_radius_mm, image_size)

    def _estimate_covered(self, mask: np.ndarray | None) -> bool:
        """Whether the arm's image covers where the cube was last seen."""
        estimate = self.state.position_mm
        if mask is None or estimate is None:
            return False
        half = 0.5 * self.cube_size_mm
        corners = estimate + np.array([[dx, dy, dz] for dx in (-half, half) for dy in (-half, half)
                                       for dz in (-half, half)])
        pixels = self.locator.model.project(corners)
        if not np.isfinite(pixels).all():
            return False
        x0, y0 = np.floor(pixels.min(axis=0)).astype(int)
        x1, y1 = np.ceil(pixels.max(axis=0)).astype(int)
        return box_touches(mask, (int(x0), int(y0), int(x1 - x0), int(y1 - y0)))

    def _hold(self) -> bool:
        self.state.held += 1
        self.state.covered = True
        return False

    def _drop(self, reason: str) -> bool:
        changed = self.state.position_mm is not None
        self.state.position_mm, self.state.reason, self.state.covered = None, reason, False
        return changed

    def observe(self, image: np.ndarray, tool_mm: np.ndarray | None) -> bool:
        """Update from one frame; True when the estimate changed (a new position, or dropped)."""
        estimate = self.state.position_mm
        if estimate is not None and tool_mm is not None and \
                np.linalg.norm(np.asarray(tool_mm)[:2] - estimate[:2]) < self.occlusion_radius_mm:
            return self._hold()
        location = self.locator.locate(image)
        detection = location.detection
        mask = self._arm_mask(tool_mm, (image.shape[1], image.shape[0]))
        blob_covered = mask is not None and detection.bbox is not None and box_touches(mask, detection.bbox)
        if blob_covered or (not location.found and self._estimate_covered(mask)):
            if estimate is not None:
                return self._hold()
            return self._drop(ARM_COVERING if blob_covered else "the arm covers the cube's last place")
        if not location.found:
            return self._drop(location.reason)
        self.state.position_mm = np.asarray(location.point_mm, dtype=float)
        self.state.updates += 1
        self.state.reason, self.state.covered = "", False
        return True

    def forget(self) -> None:
        """After a reset the cube has moved: the next detection is taken whatever the arm does."""
        self.state = TrackedTarget(reason="forgotten (the reset moved the cube): waiting for a detection")

    def reward_for(self, tool_mm: np.ndarray) -> RewardResult | None:
        if self.state.position_mm is None:
            return None
        return self.reward(tool_mm, self.state.position_mm)
