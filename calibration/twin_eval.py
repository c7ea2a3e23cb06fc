"""Measure target localisation against a twin's ground truth (duck-typed: no import of ``sim_twin``).

Shared by the twin tests and ``benchmarks/bench_calibration.py`` so both measure the same thing. The twin
must offer ``place_cube``, ``hide_cube``, ``show_cube``, ``cube_position_mm``, ``settle``, ``move_to``,
``is_reachable``, ``set_light_scale`` and ``render`` (and ``wait_for_fresh_frames`` where its frames lag the scene).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from calibration.target import TargetLocator

# Where the arm waits while the cube is observed: beside the workspace, on the side away from the cube,
# so it neither occludes the cube nor stands in the picture where the cube could be.
PARK_MM = (150.0, 200.0, 160.0)


@dataclass(frozen=True)
class LocalisationReport:
    placements: int
    detected: int
    mean_error_mm: float
    max_error_mm: float
    errors_mm: tuple[float, ...]


def random_cube_spot(
    rng: np.random.Generator,
    stretch_mm: tuple[float, float] = (160.0, 290.0),
    angle_deg: tuple[float, float] = (-50.0, 50.0),
) -> tuple[float, float]:
    """A spot in the reacher's workspace, uniform over the annulus sector."""
    r = np.sqrt(rng.uniform(stretch_mm[0] ** 2, stretch_mm[1] ** 2))
    a = np.deg2rad(rng.uniform(*angle_deg))
    return float(r * np.cos(a)), float(r * np.sin(a))


def wait_for_fresh_frames(twin: Any) -> None:
    """After the scene changed, run the twin until its cameras show the change: a realistic twin's frame shows
    the scene a latency ago (up to ~150 ms), longer than the cube takes to come to rest."""
    wait = getattr(twin, "wait_for_fresh_frames", None)
    if wait is not None:
        wait()


def park_arm(twin: Any, away_from_y: float) -> None:
    """Move the arm to the park pose on the other side of the workspace."""
    x, y, z = PARK_MM
    twin.move_to(np.array([x, -y if away_from_y > 0 else y, z]))


class TwinCubePlacer:
    """``CubePlacer`` on the twin: the cube is set down where the arm would release it.

    The arm's belief is the spot itself: its reported tip is there, so its true tip, and the cube under it, is
    at the spot minus the twin's arm error (``arm_error_mm``: reported - true; zero on the clean twin), as a real
    arm misplaces what it believes it placed exactly. The frames after the call show the cube at rest there.
    """

    def __init__(self, twin: Any, settle_s: float = 1.0) -> None:
        self.twin, self.settle_s = twin, settle_s

    def place_cube_at(self, x_mm: float, y_mm: float) -> np.ndarray:
        error = np.asarray(getattr(self.twin, "arm_error_mm", lambda: np.zeros(3))(), dtype=float)
        park_arm(self.twin, y_mm)
        self.twin.show_cube()
        self.twin.place_cube(x_mm - error[0], y_mm - error[1], yaw_deg=0.0)
        self.twin.settle(self.settle_s)
        wait_for_fresh_frames(self.twin)
        return np.array([x_mm, y_mm, self.twin.table_height_mm + self.twin.cube_size_mm / 2.0])


def on_table_spots(count: int, seed: int) -> np.ndarray:
    """Spots spread over the reacher's workspace for the on-table check."""
    rng = np.random.default_rng(seed)
    return np.array([random_cube_spot(rng) for _ in range(count)])


def measure_localisation(
    twin: Any,
    locator: TargetLocator,
    camera: str,
    placements: int,
    seed: int,
    width: int = 640,
    height: int = 480,
    settle_s: float = 1.0,
) -> LocalisationReport:
    """Place the cube at random spots; compare the located point with the twin's cube centre."""
    rng = np.random.default_rng(seed)
    twin.show_cube()
    errors, detected = [], 0
    for _ in range(placements):
        x, y = random_cube_spot(rng)
        park_arm(twin, y)
        twin.place_cube(x, y, yaw_deg=float(rng.uniform(0.0, 90.0)))
        twin.settle(settle_s)
        wait_for_fresh_frames(twin)
        location = locator.locate(twin.render(camera, width=width, height=height))
        if location.found:
            detected += 1
            errors.append(float(np.linalg.norm(location.point_mm - np.asarray(twin.cube_position_mm()))))
        else:
            errors.append(float("inf"))
    finite = np.asarray(errors)
    return LocalisationReport(
        placements, detected, float(np.mean(finite)), float(np.max(finite)), tuple(errors)
    )


def count_false_detections(
    twin: Any,
    locator: TargetLocator,
    camera: str,
    scenes: int,
    seed: int,
    width: int = 640,
    height: int = 480,
) -> int:
    """Hide the cube, move the arm to random reachable poses, count frames in which a target is found."""
    rng = np.random.default_rng(seed)
    twin.hide_cube()
    false = 0
    try:
        for _ in range(scenes):
            for _attempt in range(20):
                x, y = random_cube_spot(rng)
                target = np.array([x, y, rng.uniform(20.0, 160.0)])
                if twin.is_reachable(target):
                    twin.move_to(target)
                    break
            false += int(locator.locate(twin.render(camera, width=width, height=height)).found)
    finally:
        twin.show_cube()
    return false
