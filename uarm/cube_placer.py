"""The arm puts the cube on the table at a spot, for the calibration's on-table check (a
``calibration.routine.CubePlacer`` on the robot): pick it with the reset's pick (``pick_cube``), carry it over
the spot, lower it until it rests on the table, release it, lift and wait out of the top camera's view.

What it returns is where the *arm* believes the cube's centre is: the reported tip position at the release,
minus half the cube. The detector's error is measured against that, as the reward measures the tool tip
against the detected cube. Only the arm's move / pump vocabulary is used (``PickAndDropArm`` plus
``position_mm``), so the twin and the ROS arm both drive it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from uarm.reset_routine import Box, DropResetConfig, PickAndDropArm, pick_cube

_RESET = DropResetConfig()


class PlacingArm(PickAndDropArm, Protocol):
    def position_mm(self) -> np.ndarray: ...


class CubePlacementError(RuntimeError):
    """The cube could not be found or picked: the on-table check cannot go on (one line, saying which)."""


def on_table_spots(count: int, seed: int, box: Box = _RESET.accepted_xy) -> np.ndarray:
    """(count, 2) spots in mm, uniform over ``box``: by default where the reset accepts a landed cube, the
    spots the reacher's episodes start from (and inside the reset's pickable area, for the next pick)."""
    rng = np.random.default_rng(seed)
    return np.array([box.sample(rng) for _ in range(count)], dtype=float).reshape(-1, 2)


class ArmCubePlacer:
    """``place_cube_at(x, y)`` picks the cube where ``locate_cube`` finds it from ``detect_pose_mm`` after
    ``settle`` (where the last call put it down when it is not seen), and sets it down at (x, y). After the
    release the arm waits at ``detect_pose_mm`` and ``settle`` runs, so the next frame shows the cube at rest
    and no arm."""

    def __init__(self, arm: PlacingArm, locate_cube: Callable[[], np.ndarray | None], table_height_mm: float,
                 cube_size_mm: float, detect_pose_mm: np.ndarray, settle: Callable[[], None] | None = None,
                 config: DropResetConfig = _RESET) -> None:
        self.arm, self.locate_cube, self.config = arm, locate_cube, config
        self.table_height_mm, self.cube_size_mm = float(table_height_mm), float(cube_size_mm)
        self.detect_pose_mm = np.asarray(detect_pose_mm, float).reshape(3)
        self.settle = settle
        self.cube_mm: np.ndarray | None = None  # where the arm believes it last put the cube
        self._aside = False  # the arm waits, settled, at the detect pose

    def _watch_from_aside(self) -> None:
        self.arm.move_to(self.detect_pose_mm, self.config.travel_speed_mm_per_s)
        if self.settle is not None:
            self.settle()

    def place_cube_at(self, x_mm: float, y_mm: float) -> np.ndarray:
        c = self.config
        if not self._aside:
            self._watch_from_aside()
        # Picked where it is seen, not where it was believed put: the cup holds the cube off-centre by the
        # pick's error and sets it down off by as much again, so picking at the belief adds every placement's
        # error to the next (on the realistic twin 2, 4, ... 11 mm after six spots instead of about 1 mm).
        cube = self.locate_cube()
        if cube is None:
            cube = self.cube_mm  # not seen: where the last placement left it
        if cube is None:
            raise CubePlacementError("the cube was not found on the table before the on-table check")
        self._aside = False
        cube = np.asarray(cube, float).reshape(3)
        if not c.pickable_xy.contains(cube):
            raise CubePlacementError(f"the cube at ({cube[0]:.0f}, {cube[1]:.0f}) mm is outside the pickable area")
        self.cube_mm = None  # from here on its place is unknown until it is released
        if not pick_cube(self.arm, cube, self.table_height_mm, self.cube_size_mm, c):
            raise CubePlacementError(
                f"the cup did not seal on the cube at ({cube[0]:.0f}, {cube[1]:.0f}) mm")
        # Tip on the held cube's top, pressed in as at the pick: the cube's bottom then rests on the table.
        top = self.table_height_mm + self.cube_size_mm
        self.arm.move_to(np.array([x_mm, y_mm, top + c.approach_clearance_mm]), c.travel_speed_mm_per_s)
        self.arm.move_to(np.array([x_mm, y_mm, top - c.press_mm]), c.descend_speed_mm_per_s)
        tip = np.asarray(self.arm.position_mm(), float).reshape(3)
        self.arm.set_pump(False)
        self.arm.run_for(c.seal_wait_s)
        self.arm.move_to(np.array([x_mm, y_mm, top + c.lift_clearance_mm]), c.travel_speed_mm_per_s)
        believed = tip - np.array([0.0, 0.0, self.cube_size_mm / 2.0 - c.press_mm])
        self.cube_mm = believed
        self._watch_from_aside()
        self._aside = True  # the next placement locates the cube from here without moving
        return believed
