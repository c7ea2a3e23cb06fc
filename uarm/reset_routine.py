"""The physical reset of the reacher (paper, appendix "Real-world Robot Experiments"): pick the cube up with
the suction cup, drop it from a height at a random spot like a die, re-locate it and go to the start pose.

Only the arm's move / pump vocabulary is used, so a ROS reset node can run the same routine against the real
driver by passing its own arm object and cube locator.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from uarm.backend import PUMP_HOLDING
from uarm.kinematics import UnreachableError


class PickAndDropArm(Protocol):
    """What the routine needs from an arm (the twin and a real-arm driver both provide it)."""

    def move_to(self, xyz_mm: np.ndarray, speed_mm_per_s: float = 100.0) -> None: ...

    def set_pump(self, on: bool) -> None: ...

    def pump_status(self) -> int: ...

    def run_for(self, seconds: float) -> None: ...


@dataclass(frozen=True)
class Box:
    """Axis-aligned box in robot-frame mm."""

    low: tuple[float, ...]
    high: tuple[float, ...]

    def contains(self, point: np.ndarray) -> bool:
        p = np.asarray(point, float)[: len(self.low)]
        return bool(np.all(p >= self.low) and np.all(p <= self.high))

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(self.low, self.high)

    def clip(self, point: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(point, float), self.low, self.high)


@dataclass(frozen=True)
class DropResetConfig:
    """Heights are above the table top; boxes are in robot-frame mm."""

    release_xy: Box = Box((185.0, -80.0), (255.0, 80.0))
    release_height_mm: tuple[float, float] = (70.0, 110.0)
    pickable_xy: Box = Box((150.0, -150.0), (300.0, 150.0))  # where the cup can reach the cube top
    accepted_xy: Box = Box((170.0, -100.0), (270.0, 100.0))  # where a landed cube starts an episode
    approach_clearance_mm: float = 40.0
    press_mm: float = 0.5  # push into the cube top so the cup seals
    lift_clearance_mm: float = 70.0
    travel_speed_mm_per_s: float = 200.0
    descend_speed_mm_per_s: float = 60.0
    seal_wait_s: float = 0.15
    settle_s: float = 1.5
    max_attempts: int = 4


@dataclass
class DropResult:
    success: bool
    attempts: int
    """Pick-and-drop attempts actually made (0: the cube was not found or not pickable before the first)."""
    cube_mm: np.ndarray | None
    reason: str = ""
    failed_attempts: tuple[str, ...] = ()
    """Why each attempt that did not end the reset failed, in order (the retries' outcomes)."""


def pick_and_drop(
    arm: PickAndDropArm,
    locate_cube: Callable[[], np.ndarray | None],
    rng: np.random.Generator,
    start_mm: np.ndarray,
    table_height_mm: float,
    cube_size_mm: float,
    config: DropResetConfig = DropResetConfig(),
    detect_pose_mm: np.ndarray | None = None,
    settle: Callable[[], None] | None = None,
) -> DropResult:
    """Run pick -> lift -> release at a random point -> settle -> start pose, retrying a bounded number of
    times until the cube rests inside `config.accepted_xy`. The arm always ends at `start_mm`.

    Every detection of the cube first moves the arm to ``detect_pose_mm`` (out of the camera's view) when one
    is given, then runs ``settle`` (as ``calibration.routine.collect_tag_samples`` does after each move: it
    waits out the arm's ringing and the camera's latency, and ``locate_cube`` then uses only detections in
    frames stamped after it), so the cube is never located in a frame taken while the arm still moved."""

    def detect() -> np.ndarray | None:
        if detect_pose_mm is not None:
            arm.move_to(np.asarray(detect_pose_mm, float), config.travel_speed_mm_per_s)
        if settle is not None:
            settle()
        return locate_cube()

    reason = ""
    failed: list[str] = []
    attempts = 0
    cube = detect()
    for attempt in range(1, config.max_attempts + 1):
        if cube is None:
            reason = "cube not found"
            break
        if not config.pickable_xy.contains(cube):
            reason = f"cube at ({cube[0]:.0f}, {cube[1]:.0f}) mm is outside the pickable area"
            break
        attempts = attempt
        try:
            grabbed = pick_cube(arm, cube, table_height_mm, cube_size_mm, config)
        except UnreachableError as error:
            reason = str(error)
            failed.append(reason)
            break
        release = np.append(
            config.release_xy.sample(rng), table_height_mm + rng.uniform(*config.release_height_mm)
        )
        if grabbed:
            arm.move_to(release, config.travel_speed_mm_per_s)
        arm.set_pump(False)
        arm.run_for(config.settle_s)  # the cube falls, bounces and comes to rest
        cube = detect()
        if grabbed and cube is not None and config.accepted_xy.contains(cube):
            arm.move_to(np.asarray(start_mm, float), config.travel_speed_mm_per_s)
            return DropResult(True, attempt, cube, failed_attempts=tuple(failed))
        reason = (
            "the cup did not seal on the cube" if not grabbed else "the cube landed outside the accepted area"
        )
        failed.append(reason)
    arm.set_pump(False)
    cube = detect()  # where it was left, seen before the start pose (the detect pose is out of the way)
    arm.move_to(np.asarray(start_mm, float), config.travel_speed_mm_per_s)
    return DropResult(False, attempts, cube, reason, tuple(failed))


def pick_cube(
    arm: PickAndDropArm,
    cube: np.ndarray,
    table_height_mm: float,
    cube_size_mm: float,
    config: DropResetConfig,
) -> bool:
    """Approach, descend, pump on and lift; True when the pump reports holding the cube (else the pump is off).
    Shared by the reset and ``uarm.cube_placer`` (the calibration's on-table check)."""
    top = float(cube[2]) + cube_size_mm / 2.0
    above = np.array([cube[0], cube[1], top + config.approach_clearance_mm])
    arm.move_to(above, config.travel_speed_mm_per_s)
    arm.move_to(np.array([cube[0], cube[1], top - config.press_mm]), config.descend_speed_mm_per_s)
    arm.set_pump(True)
    arm.run_for(config.seal_wait_s)
    held = arm.pump_status() == PUMP_HOLDING
    lift_z = max(top + config.lift_clearance_mm, table_height_mm + cube_size_mm + config.lift_clearance_mm)
    arm.move_to(np.array([cube[0], cube[1], lift_z]), config.travel_speed_mm_per_s)
    if not held:
        arm.set_pump(False)
    return held and arm.pump_status() == PUMP_HOLDING
