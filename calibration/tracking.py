"""Hold the cube's position between detections: the arm hides the cube from the top camera when it hovers
above it, and a half-hidden blob would drag the estimate. The cube does not move within an episode, so a
detection made while the tool is near the last estimate is ignored and the estimate is held."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibration.reward import ReachReward, RewardResult
from calibration.target import TargetLocator


@dataclass
class TrackedTarget:
    position_mm: np.ndarray | None = None
    updates: int = 0
    held: int = 0


class TargetTracker:
    def __init__(self, locator: TargetLocator, reward: ReachReward, occlusion_radius_mm: float = 60.0) -> None:
        self.locator = locator
        self.reward = reward
        self.occlusion_radius_mm = occlusion_radius_mm
        self.state = TrackedTarget()

    def observe(self, image: np.ndarray, tool_mm: np.ndarray | None) -> bool:
        """Update from one frame; True when the estimate changed."""
        estimate = self.state.position_mm
        if estimate is not None and tool_mm is not None and \
                np.linalg.norm(np.asarray(tool_mm)[:2] - estimate[:2]) < self.occlusion_radius_mm:
            self.state.held += 1
            return False
        location = self.locator.locate(image)
        if not location.found:
            return False
        self.state.position_mm = np.asarray(location.point_mm, dtype=float)
        self.state.updates += 1
        return True

    def forget(self) -> None:
        """After a reset the cube has moved: the next detection is taken whatever the arm does."""
        self.state = TrackedTarget()

    def reward_for(self, tool_mm: np.ndarray) -> RewardResult | None:
        if self.state.position_mm is None:
            return None
        return self.reward(tool_mm, self.state.position_mm)
