"""The arm's motion limits, declared once: the largest relative step and the tool speed.

The driver (``ArmNodeConfig``, ``SupervisorLimits``), the learner's env (``ReacherEnvConfig``), the view's step
tracker and the supervisor all read these, so none of them accepts a value another refuses. The workspace is
the safety geometry's (``uarm.safety``, ``config/ros/safety.yaml``), read by the same parts. Plain numbers: the
settings built from them (``ros_nodes.params.motion_setting``) live where ``sslrl_core.settings`` may be imported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class MotionLimit:
    """A positive limit in SI units: ``default``, and the largest value any part may be configured with."""

    default: float
    high: float
    unit: str
    help: str

    def problem(self, name: str, value: float) -> str | None:
        """Why ``value`` is not allowed (one line naming ``name``), or None."""
        if isinstance(value, (int, float)) and math.isfinite(value) and 0 < value <= self.high:
            return None
        return f"{name} must be in (0, {self.high:g}] {self.unit}, got {value}"


MAX_STEP_M = MotionLimit(0.015, 0.05, "m", "largest relative move per axis and step")
# 0.2 m/s: 4.x's fastest (F200); the serial backend clamps a 3.x arm further (its F10000 mm/min) and says so.
SPEED_M_PER_S = MotionLimit(0.15, 0.2, "m/s", "tool speed of moves")
