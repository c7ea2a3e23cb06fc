"""Routines obey the stop latch: an e-stop engaged in the middle of the reset or the calibration aborts it (the
service answers "aborted" naming the stop) and no goal is sent after it; after the release the arm works."""

from __future__ import annotations

import shutil
import time

import pytest

from ros_nodes import contract
from tests.ros.helpers import FAST_STACK, ROOT, start, stop, wait_for
from tests.ros.stop_harness import ArmProbe, call_async, timed_call

# Real driver, emulator and twin processes measured beside CPU burners: long, so out of `make test-fast`.
pytestmark = pytest.mark.slow


@pytest.fixture
def routine_stack(tmp_path):
    calibrations = tmp_path / "calibration"
    calibrations.mkdir()
    for camera in ("top", "front"):
        source = ROOT / "config" / "calibration" / f"twin_{camera}.yaml"
        if source.exists():
            shutil.copy(source, calibrations / source.name)
    proc = start("-m", "sslrl", "up", "twin", "--only", "twin,target,calibration,reset", "--quiet",
                 "--log-dir", str(tmp_path / "logs"), *FAST_STACK, "--set", "twin.real_time=true",
                 "--set", "twin.speed_m_per_s=0.12", "--set", "twin.raw_rate_hz=2.0",
                 "--set", f"calibration.directory={calibrations}")
    yield proc
    stop(proc)


@pytest.mark.parametrize("service", [contract.RESET, contract.CALIBRATE], ids=["reset", "calibration"])
def test_an_estop_mid_routine_aborts_it(routine_stack, service):
    arm = ArmProbe("routine_probe")
    goals: list[float] = []
    arm.probe.node.create_subscription(contract.GOAL.type, contract.GOAL.name,
                                       lambda m: goals.append(time.monotonic()), contract.GOAL.qos_sub)
    routine = arm.probe.node.create_client(service.type, service.name)
    try:
        arm.wait_ready(120)
        wait_for(routine.service_is_ready, 60, f"{service.name}")
        seen = len(goals)
        future, done = call_async(routine, service.type.Request())
        wait_for(lambda: len(goals) >= seen + 2, 60, f"the {service.name} routine's second goal")
        _, reply = timed_call(arm.estop, contract.ARM_ESTOP.type.Request())
        t_engaged = time.monotonic()
        assert reply.success, reply.message
        assert done.wait(30), f"{service.name} did not end after the e-stop"
        response = future.result()
        assert not response.success and "aborted" in response.message, response.message
        assert "EMERGENCY STOP" in response.message or "interrupted" in response.message, response.message
        time.sleep(1.0)
        late = [t for t in goals if t > t_engaged + 0.3]
        assert not late, f"{len(late)} goal(s) sent after the e-stop"
        timed_call(arm.release, contract.ARM_RELEASE.type.Request())
        result = arm.result_for(arm.send_goal((0.2, 0.0, 0.13)), 30)
        assert result.level == result.OK, result.message
    finally:
        arm.close()
