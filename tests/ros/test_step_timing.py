"""Late steps: counted, warned about at a bounded rate as they happen, and summarised with p50 / p95 (the robot
env's StepTiming, on a clock the test drives)."""

from __future__ import annotations

import pytest

from ros_nodes.step_timing import StepTiming


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_late_periods_are_counted_and_warned_about_at_most_every_ten_seconds():
    clock, warnings = Clock(), []
    timing = StepTiming(margin=0.25, warn_every_s=10.0, warn=warnings.append, clock=clock)
    start = 0.0
    periods = [0.2] * 10 + [0.3] * 30 + [0.2] * 10  # 30 late steps (0.3 s > 0.25 s) over 9 s, then on time
    for period in periods:
        start += period
        clock.now = start + 0.05
        timing.record(start, start + 0.05, step_period_s=0.2, step_timeout_s=5.0)
    assert timing.late == 30
    assert len(warnings) == 1 and "period 0.300 s > 0.250 s" in warnings[0] and "(1 in all)" in warnings[0]
    clock.now += 10.0  # ten seconds on: the next late step warns again, with the count since the last warning
    timing.record(clock.now, clock.now + 0.05, step_period_s=0.2, step_timeout_s=5.0)
    assert timing.late == 31 and len(warnings) == 2 and "30 late steps since the last warning" in warnings[1]
    summary = timing.summary()
    assert summary["late_steps"] == 31 and summary["step_p50_s"] == pytest.approx(0.05)
    assert summary["step_period_median_s"] == pytest.approx(0.3)


def test_a_restart_drops_the_period_and_without_a_period_late_means_half_the_timeout():
    warnings = []
    timing = StepTiming(warn=warnings.append)
    assert not timing.record(0.0, 0.1, 0.2, 5.0)
    timing.restart()  # a reset took 20 s: not a late step
    assert not timing.record(20.0, 20.1, 0.2, 5.0)
    durations = [0.1] * 18 + [2.6, 3.0]  # no control period: late once a step takes over 2.5 s
    late = [timing.record(100.0 + i * 10, 100.0 + i * 10 + d, 0.0, 5.0) for i, d in enumerate(durations)]
    assert late == [False] * 18 + [True, True] and timing.late == 2 and len(warnings) == 1
    assert "took 2.600 s > 2.500 s" in warnings[0]
    summary = timing.summary()
    assert summary["step_p50_s"] == pytest.approx(0.1) and 2.0 < summary["step_p95_s"] < 3.0  # 2 slow of 22
    assert StepTiming().summary() == {"late_steps": 0, "step_p50_s": None, "step_p95_s": None,
                                      "step_period_median_s": None}


def test_a_negative_margin_is_refused():
    with pytest.raises(ValueError, match="late_step_margin"):
        StepTiming(margin=-0.1)
