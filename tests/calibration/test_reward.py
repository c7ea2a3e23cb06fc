"""The paper's reward: 1 strictly under the threshold, else -1e-3, with the distance and a success flag."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.reward import STEP_PENALTY, ReachReward, reach_reward


def test_reward_inside_and_outside_threshold() -> None:
    target = np.array([200.0, 0.0, 30.0])
    inside = reach_reward(target + [0, 0, 10.0], target, threshold_mm=20.0)
    assert (inside.reward, inside.success) == (1.0, True)
    assert inside.distance_mm == pytest.approx(10.0)
    outside = reach_reward(target + [30.0, 40.0, 0.0], target, threshold_mm=20.0)
    assert (outside.reward, outside.success) == (STEP_PENALTY, False)
    assert outside.distance_mm == pytest.approx(50.0)


def test_threshold_is_strict_and_configurable() -> None:
    target = np.zeros(3)
    assert not reach_reward([15.0, 0, 0], target, threshold_mm=15.0).success
    assert ReachReward(threshold_mm=15.01)([15.0, 0, 0], target).reward == 1.0
    with pytest.raises(ValueError, match="positive"):
        ReachReward(threshold_mm=0.0)


def test_bad_points_are_refused() -> None:
    with pytest.raises(ValueError, match="3-D points"):
        reach_reward([1.0, 2.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="re-detect"):
        reach_reward([1.0, 2.0, 3.0], [np.nan, 0.0, 0.0])
