"""A fault that needs a person, on the real driver node and the emulated arm: the arm's port vanishes (or its
power goes), the move comes back as a link (power) fault, and the learner's env (as the workspace calls it for
such a fault) engages the driver's latched stop, says on /learner/status what happened and to run `sslrl resume`,
waits, and carries on once `sslrl resume` releases the latch; `sslrl status` shows both.

This is the learner + driver chain at its smallest real level (the learner's RosReacherEnv in this process, the
real driver node, the emulator's pty): the twin-serial stack has no way to make its pty vanish from outside. The
workspace's side (which faults are held, the retries that start over after a release) is tested in
tests/core/test_env_faults.py."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped

from ros_nodes import contract
from ros_nodes.ros_env import ArmFault, RosReacherEnv
from tests.ros.emulator_process import EmulatorProcess
from tests.ros.helpers import Probe, sslrl, start, stop, wait_for


@pytest.mark.slow
@pytest.mark.parametrize("fault", ["link", "power"])
def test_a_fault_that_needs_a_person_latches_the_arm_reports_it_and_the_learner_carries_on_after_resume(
        tmp_path, fault):
    """link: the arm's port vanishes (its pty closed) and comes back as a new device 4 s later; power: the arm's
    12 V supply goes and is switched on again before `sslrl resume`."""
    link = tmp_path / "uarm"
    emulator = EmulatorProcess(link)
    driver = start("-m", "ros_nodes.driver_node", "--ros-args", "-p", f"port:={link}", "-p", "command_timeout_s:=0.3",
                   "-p", "move_timeout_s:=3.0", "-p", "speed_m_per_s:=0.2", "-p", "watchdog_timeout_s:=30.0")
    probe = Probe()
    env = RosReacherEnv(node_name="learner_hold_probe", step_timeout_s=20.0)
    hold = None
    try:
        drivers, learner, latches, results = [], [], [], []
        probe.node.create_subscription(contract.DRIVER_STATUS.type, contract.DRIVER_STATUS.name,
                                       lambda m: drivers.append({kv.key: kv.value for kv in m.status[0].values}),
                                       contract.DRIVER_STATUS.qos_sub)
        probe.node.create_subscription(contract.LEARNER_STATUS.type, contract.LEARNER_STATUS.name,
                                       lambda m: learner.append({kv.key: kv.value for kv in m.values} | {
                                           "message": m.message}), contract.LEARNER_STATUS.qos_sub)
        probe.node.create_subscription(contract.LATCH.type, contract.LATCH.name, latches.append,
                                       contract.LATCH.qos_sub)
        probe.node.create_subscription(contract.COMMAND_RESULT.type, contract.COMMAND_RESULT.name, results.append,
                                       contract.COMMAND_RESULT.qos_sub)
        wait_for(lambda: env.move_pub.get_subscription_count() > 0 and drivers and drivers[-1].get("state") == "ready"
                 and latches, 60, "the driver connected to the emulated arm")
        if fault == "link":
            emulator.vanish(4.0)  # the USB cable pulled: the port is gone, and back as a new device after 4 s
        else:
            emulator.power(False)
            wait_for(lambda: drivers[-1].get("external_power") == "off", 20, "the driver to see the power go")
        with pytest.raises(ArmFault, match=f"{fault} fault") as raised:
            env.step(np.array([0.5, 0.0, 0.0], np.float32))
        assert raised.value.needs_operator and env.stats["steps"] == 0

        released = []
        hold = threading.Thread(target=lambda: released.append(env.hold_for_operator(
            f"step failed: {raised.value}", raised.value.action)), daemon=True)
        hold.start()
        wait_for(lambda: latches[-1].level == latches[-1].ERROR, 20, "the driver's stop latch engaged")
        status = wait_for(lambda: learner and learner[-1]["state"] == "latched" and learner[-1], 20,
                          "the learner's latched state")
        assert f"{fault} fault" in status["message"] and "engaged the arm's stop latch" in status["message"], status
        what_to_do = {"link": "USB cable", "power": "12 V supply"}[fault]
        assert what_to_do in status["action"] and "`sslrl resume`" in status["action"], status
        shown = sslrl("status", "--seconds", "4.0", timeout=120)  # discovery takes seconds here
        assert "learner: latched:" in shown.stdout and "latch: ENGAGED" in shown.stdout, shown.stdout[-2000:]
        assert hold.is_alive() and not released  # held: the learner waits for a person

        if fault == "link":
            wait_for(lambda: link.exists(), 30, "the port back")
        else:
            emulator.power(True)
            wait_for(lambda: drivers[-1].get("external_power") == "on", 20, "the driver to see the power back")
        resumed = sslrl("resume", timeout=120)
        assert resumed.returncode == 0, resumed.stdout + resumed.stderr
        hold.join(timeout=20)
        assert released == [True] and learner[-1]["state"] == "running" and env.stats["operator_holds"] == 1
        assert latches[-1].level == latches[-1].OK

        # carries on: the driver re-opens the port that came back, and a move is done again
        move = Vector3Stamped()
        for attempt in range(5):  # the first call after the port came back may be the one that re-opens it
            before = len(results)
            move.header.stamp = probe.node.get_clock().now().to_msg()
            move.vector.x = 0.005 * (-1) ** attempt
            env.move_pub.publish(move)
            result = wait_for(lambda n=before: len(results) > n and results[-1], 20, "the move's result")
            if result.level == result.OK:
                break
        assert result.level == result.OK, result.message
    finally:
        if hold is not None and hold.is_alive():
            sslrl("resume", timeout=60)
            hold.join(timeout=10)
        env.close()
        probe.close()
        stop(driver)
        emulator.stop()
