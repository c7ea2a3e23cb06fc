"""The operator's commands without a ROS CLI, against the twin node: `sslrl estop`, `resume`, `pump`, `home`."""

from __future__ import annotations

import pytest

from ros_nodes import contract
from tests.ros.helpers import sslrl, start, stop, wait_for
from tests.ros.stop_harness import ArmProbe, timed_call


@pytest.mark.slow
def test_operator_commands_against_the_twin():
    twin = start("-m", "ros_nodes.twin_node", "--ros-args", "-p", "raw_rate_hz:=0.0", "-p", "small_rate_hz:=2.0")
    arm = ArmProbe("operator_probe")
    try:
        arm.wait_ready()
        away = arm.result_for(arm.send_goal((0.24, 0.05, 0.10)))
        assert away.level == away.OK, away.message
        assert timed_call(arm.pump, contract.PUMP.type.Request(data=True))[1].success

        done = sslrl("pump", "off", timeout=120)
        assert done.returncode == 0, done.stderr
        assert "sslrl pump: pump off, status 0" in done.stdout

        done = sslrl("estop", timeout=120)
        assert done.returncode == 0, done.stderr
        assert "EMERGENCY STOP engaged" in done.stdout and "learner: not running" in done.stdout
        wait_for(lambda: arm.latches[-1].level == arm.latches[-1].ERROR, 5, "the latch engaged")

        refused = sslrl("home", timeout=120)  # latched: the goal is refused, with the latch's reason
        assert refused.returncode == 1, refused.stdout + refused.stderr
        assert "EMERGENCY STOP ENGAGED" in refused.stderr
        refused = sslrl("pump", "on", timeout=120)
        assert refused.returncode == 1 and "EMERGENCY STOP ENGAGED" in refused.stderr

        done = sslrl("resume", timeout=120)
        assert done.returncode == 0, done.stderr
        assert "released" in done.stdout

        done = sslrl("home", timeout=120)
        assert done.returncode == 0, done.stdout + done.stderr
        assert "at the start pose [0.2, 0.0, 0.13]" in done.stdout
    finally:
        arm.close()
        stop(twin)


def test_operator_commands_say_when_nothing_answers():
    done = sslrl("estop", "--timeout", "1", timeout=120)
    assert done.returncode == 3
    assert "NOT CONFIRMED" in done.stderr and "Cut the arm's power" in done.stderr
    done = sslrl("resume", "--timeout", "0", timeout=60)
    assert done.returncode == 2 and "--timeout must be > 0" in done.stderr
