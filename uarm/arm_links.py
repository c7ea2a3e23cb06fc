"""Where the arm's links are for a tool-tip position: the polyline shoulder -> elbow -> wrist -> top of the
suction column -> tip (mm, robot frame), from the firmware's own kinematics. The target detector projects it into
the camera to know which part of the image the arm may be covering."""

from __future__ import annotations

import math

import numpy as np

from uarm.kinematics import ArmGeometry, inverse_kinematics

_SWIFT_PRO = ArmGeometry()


def arm_link_points_mm(tool_mm: np.ndarray, geometry: ArmGeometry = _SWIFT_PRO) -> np.ndarray:
    """(5, 3) joint points of the arm holding its tip at ``tool_mm`` (elbow up, as the firmware); raises
    ``UnreachableError`` where no arm configuration exists."""
    tip = np.asarray(tool_mm, dtype=float).reshape(3)
    _base, lower, upper = np.radians(inverse_kinematics(tip, geometry))
    g = geometry
    radial = math.hypot(tip[0], tip[1])
    direction = np.array([tip[0], tip[1]]) / radial if radial > 1e-9 else np.array([1.0, 0.0])

    def at(stretch_mm: float, height_mm: float) -> np.ndarray:
        return np.array([*(stretch_mm * direction), height_mm])

    shoulder = (g.shoulder_forward_mm, g.shoulder_height_mm)
    elbow = (shoulder[0] + g.lower_arm_mm * math.cos(lower), shoulder[1] + g.lower_arm_mm * math.sin(lower))
    wrist = (elbow[0] + g.upper_arm_mm * math.cos(upper), elbow[1] - g.upper_arm_mm * math.sin(upper))
    column_top = (wrist[0] + g.tool_front_mm, wrist[1])
    return np.array([at(*shoulder), at(*elbow), at(*wrist), at(*column_top), tip])
