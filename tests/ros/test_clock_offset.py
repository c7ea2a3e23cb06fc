"""The learner host's clock against the robot host's: NTP's four-timestamp arithmetic, the warning and refusal
bounds, and the exchange over real rclpy nodes (a robot clock shifted on purpose)."""

from __future__ import annotations

import time

import pytest

from ros_nodes.clock_offset import (
    REFUSE_OFFSET_S,
    ClockOffset,
    ClockSample,
    best_offset,
    check_offset,
    serve_clock,
)
from tests.ros.helpers import Probe

MS = 1_000_000


def _exchange(offset_ms: float, out_ms: float, back_ms: float, serve_ms: float = 1.0, t1_ms: float = 1000.0):
    """The four stamps of one probe when the robot's clock is ``offset_ms`` ahead and the two legs take
    ``out_ms`` and ``back_ms``."""
    t1 = t1_ms * MS
    t2 = t1 + (out_ms + offset_ms) * MS
    t3 = t2 + serve_ms * MS
    t4 = t3 - offset_ms * MS + back_ms * MS
    return ClockSample(int(t1), int(t2), int(t3), int(t4))


def test_a_symmetric_exchange_gives_the_offset_and_the_round_trip():
    sample = _exchange(offset_ms=30.0, out_ms=2.0, back_ms=2.0)
    assert sample.offset_ns == pytest.approx(30 * MS)
    assert sample.delay_ns == pytest.approx(4 * MS)  # the robot's 1 ms of serving is not on the wire


def test_an_asymmetric_exchange_is_off_by_at_most_half_the_round_trip():
    sample = _exchange(offset_ms=-12.0, out_ms=1.0, back_ms=7.0)
    offset = best_offset([sample])
    assert offset.offset_s == pytest.approx(-0.015)  # -12 ms, off by (1 - 7) / 2
    assert abs(offset.offset_s - -0.012) <= offset.error_bound_s + 1e-12
    assert offset.error_bound_s == pytest.approx(0.004)


def test_the_least_delayed_sample_wins():
    queued = _exchange(offset_ms=5.0, out_ms=40.0, back_ms=1.0)  # sat in a queue on the way out
    clean = _exchange(offset_ms=5.0, out_ms=0.5, back_ms=0.5, t1_ms=2000.0)
    offset = best_offset([queued, clean, queued])
    assert offset.offset_s == pytest.approx(0.005) and offset.samples == 3
    with pytest.raises(ValueError):
        best_offset([])


def test_small_offsets_pass_larger_ones_warn_and_beyond_50_ms_refuse_unless_allowed():
    assert check_offset(ClockOffset(0.004, 0.001, 8), allow=False) is None
    warning = check_offset(ClockOffset(-0.02, 0.001, 8), allow=False)
    assert "-20.000 ms" in warning and "applied" in warning
    big = ClockOffset(REFUSE_OFFSET_S + 0.01, 0.001, 8, host="robot-pi")
    with pytest.raises(ValueError, match=r"to robot-pi: \+60.000 ms.*--allow-clock-offset"):
        check_offset(big, allow=False)
    assert "+60.000 ms" in check_offset(big, allow=True)
    assert check_offset(ClockOffset(0.012, 0.016, 8), allow=False) is None  # 12 ms +- 8 ms: may be 4 ms
    with pytest.raises(ValueError):
        check_offset(ClockOffset(0.07, 0.016, 8), allow=False)  # 70 ms +- 8 ms: surely over 50 ms


@pytest.fixture
def shifted_robot_clock():
    """The robot host's clock server, 80 ms ahead of this process's clock."""
    robot = Probe("clock_server")
    serve_clock(robot.node, clock_ns=lambda: time.time_ns() + 80 * MS)
    yield
    robot.close()


def test_the_env_measures_refuses_and_when_allowed_applies_the_robot_clock(shifted_robot_clock):
    from ros_nodes.ros_env import RosReacherEnv

    env = RosReacherEnv(node_name="learner_clock_test", clock_probe_s=5.0)
    try:
        with pytest.raises(ValueError, match=r"clock offset to .*\+(79|80)\.\d+ ms.*over 50 ms"):
            env.measure_clock_offset()
        assert env.clock_offset is None and env._offset_ns == 0
    finally:
        env.close()
    env = RosReacherEnv(node_name="learner_clock_test", clock_probe_s=5.0, allow_clock_offset=True)
    try:
        offset = env.measure_clock_offset()
        assert offset.samples >= 1 and abs(offset.offset_s - 0.080) <= offset.error_bound_s + 0.002
        assert env._offset_ns == offset.offset_ns  # what reset() and the stamp fallback add to our clock
        assert env._timing_values()["clock_offset_s"] == offset.offset_s
    finally:
        env.close()


def test_no_probe_on_one_host_and_a_silent_robot_host_is_one_line():
    from ros_nodes.ros_env import RosReacherEnv

    env = RosReacherEnv(node_name="learner_clock_test")
    try:
        assert env.measure_clock_offset() is None and env._offset_ns == 0  # clock_probe_s 0: one host, one clock
    finally:
        env.close()
    env = RosReacherEnv(node_name="learner_clock_test", clock_probe_s=0.3)
    try:
        with pytest.raises(ValueError, match=r"did not answer on /clock_offset/reply in 0.3 s: start its side"):
            env.measure_clock_offset()
    finally:
        env.close()


def test_sslrl_status_shows_the_learners_clock_offset():
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    from ros_nodes.status import learner_line

    msg = DiagnosticStatus(message="running", values=[KeyValue(key="state", value="running"),
                                                      KeyValue(key="clock_offset_s", value="-0.00078")])
    assert learner_line(msg) == "learner: running: running [clock_offset_s -0.00078]"


def test_the_robot_hosts_launcher_answers_clock_probes():
    from ros_nodes.clock_offset import ClockProbe
    from ros_nodes.launcher import EmergencyStop

    launcher = EmergencyStop()
    learner = Probe("clock_learner")
    try:
        offset = ClockProbe(learner.node).measure(10.0)
        assert offset is not None and offset.samples >= 8
        assert abs(offset.offset_s) <= offset.error_bound_s + 0.0005  # one clock
    finally:
        learner.close()
        launcher.close()
