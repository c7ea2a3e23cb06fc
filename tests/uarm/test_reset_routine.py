"""The reset routine's order of operations with a detect pose and a settle step: every detection of the cube
comes after the move out of the camera's view and after the settle, and the arm always ends at the start pose."""

from __future__ import annotations

import numpy as np

from uarm.backend import PUMP_HOLDING, PUMP_OFF
from uarm.reset_routine import DropResetConfig, pick_and_drop

START = np.array([200.0, 0.0, 130.0])
DETECT = np.array([110.0, -190.0, 150.0])


class RecordingArm:
    def __init__(self, log: list) -> None:
        self.log, self.pump = log, False

    def move_to(self, xyz_mm, speed_mm_per_s: float = 100.0) -> None:
        self.log.append(("move", tuple(np.round(np.asarray(xyz_mm, float), 1))))

    def set_pump(self, on: bool) -> None:
        self.pump = on

    def pump_status(self) -> int:
        return PUMP_HOLDING if self.pump else PUMP_OFF

    def run_for(self, seconds: float) -> None:
        self.log.append(("wait", seconds))


def _run(cubes: list):
    log: list = []
    found = iter(cubes)

    def locate():
        log.append(("locate",))
        return next(found)

    result = pick_and_drop(RecordingArm(log), locate, np.random.default_rng(0), START, 0.0, 25.0,
                           DropResetConfig(max_attempts=2), detect_pose_mm=DETECT,
                           settle=lambda: log.append(("settle",)))
    return result, log


def _check_every_detection_settled(log: list) -> None:
    detections = [i for i, entry in enumerate(log) if entry == ("locate",)]
    assert detections
    for i in detections:
        assert log[i - 1] == ("settle",), log[i - 3:i + 1]
        assert log[i - 2] == ("move", tuple(DETECT)), log[i - 3:i + 1]
    assert log[-1] == ("move", tuple(START))


def test_a_successful_reset_detects_only_after_the_detect_pose_and_the_settle():
    result, log = _run([np.array([220.0, 10.0, 12.5]), np.array([230.0, -20.0, 12.5])])
    assert result.success and result.attempts == 1
    np.testing.assert_allclose(result.cube_mm, [230.0, -20.0, 12.5])
    _check_every_detection_settled(log)
    assert sum(entry == ("locate",) for entry in log) == 2


def test_a_failed_reset_still_settles_before_detecting_and_ends_at_the_start_pose():
    outside = np.array([290.0, 0.0, 12.5])  # pickable but outside the accepted area: every attempt fails
    result, log = _run([np.array([220.0, 0.0, 12.5]), outside, outside, outside])
    assert not result.success and "outside the accepted area" in result.reason
    np.testing.assert_allclose(result.cube_mm, outside)
    _check_every_detection_settled(log)
