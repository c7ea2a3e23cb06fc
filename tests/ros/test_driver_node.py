"""The real uArm driver node against the twin's serial emulator, in both firmware dialects, with faults on
the line: every command gets exactly one result, faults are reported, the node recovers, and nothing outside
the workspace or the arm's reach is ever sent."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import serial
from geometry_msgs.msg import PointStamped, Vector3Stamped

from ros_nodes import contract
from ros_nodes.ros_env import ArmFault, RosReacherEnv
from tests.ros.emulator_process import EmulatorProcess
from tests.ros.helpers import ROOT, Probe, stack_env, start, stop, wait_for


def _values(result) -> dict[str, str]:
    return {kv.key: kv.value for kv in result.values}


@pytest.mark.slow
@pytest.mark.parametrize("dialect", ["3.x", "4.x"])
def test_driver_node_over_a_faulty_line(tmp_path, dialect):
    link = tmp_path / "uarm"
    emulator = start("-m", "sslrl", "twin-serial", "--dialect", dialect, "--link", str(link), "--seed", "3",
                     "--boot-delay", "0.2", "--garble-rate", "0.05", "--duplicate-rate", "0.05",
                     "--no-reply-rate", "0.03")
    wait_for(link.exists, 30, "the emulated port")
    driver = start("-m", "ros_nodes.driver_node", "--ros-args", "-p", f"port:={link}", "-p", "command_timeout_s:=0.6",
                   "-p", "speed_m_per_s:=0.2", "-p", "pose_rate_hz:=5.0")
    probe = Probe()
    try:
        results, statuses = [], []
        probe.node.create_subscription(contract.COMMAND_RESULT.type, contract.COMMAND_RESULT.name, results.append,
                                       contract.COMMAND_RESULT.qos_sub)
        probe.node.create_subscription(contract.DRIVER_STATUS.type, contract.DRIVER_STATUS.name, statuses.append,
                                       contract.DRIVER_STATUS.qos_sub)
        move_pub = probe.node.create_publisher(contract.MOVE.type, contract.MOVE.name, contract.MOVE.qos_pub)
        goal_pub = probe.node.create_publisher(contract.GOAL.type, contract.GOAL.name, contract.GOAL.qos_pub)
        wait_for(lambda: move_pub.get_subscription_count() > 0 and statuses, 60, "the driver node")

        def send(pub, msg, field, xyz):
            msg.header.stamp = probe.node.get_clock().now().to_msg()
            target = getattr(msg, field)
            target.x, target.y, target.z = xyz
            before = len(results)
            pub.publish(msg)
            wait_for(lambda: len(results) > before, 20, f"a result for {xyz}")
            return results[-1]

        outcomes = [send(move_pub, Vector3Stamped(), "vector", (0.01 * (-1) ** i, 0.0, 0.0)) for i in range(10)]
        # Each move gets exactly one answer. How many a lossy line costs depends on how many commands a move
        # needs (3.x polls M2200 while the arm moves) and on timing, so the bar is "the node keeps working":
        # some moves complete, the failures say what was lost, and the goals below recover.
        done = [r for r in outcomes if r.level == r.OK]
        assert len(done) >= 3, [r.message for r in outcomes]
        assert all(r.message.startswith(("done", "failed", "interrupted")) for r in outcomes)
        # The reason is machine-readable: a lost or corrupted reply is a link fault, never an ordinary outcome.
        expected = {"done": "done", "failed": "link", "interrupted": "interrupted"}
        assert all(_values(r)["reason"] == expected[r.message.split(":")[0]] for r in outcomes), \
            [(r.message, _values(r).get("reason")) for r in outcomes]
        # A failed move is reported with the port and what went wrong on it (lost or corrupted replies).
        assert all(r.message.startswith(f"failed: {link}: ") for r in outcomes if r.level == r.ERROR), \
            [r.message for r in outcomes]
        outside = send(goal_pub, PointStamped(), "point", (0.5, 0.0, 0.1))
        assert outside.level == outside.ERROR and "outside the workspace" in outside.message
        assert _values(outside)["reason"] == "refused"
        too_far = send(move_pub, Vector3Stamped(), "vector", (0.2, 0.0, 0.0))
        assert too_far.level == too_far.ERROR and "exceeds max_step_m" in too_far.message
        assert _values(too_far)["reason"] == "refused"
        recovered = send(goal_pub, PointStamped(), "point", (0.2, 0.0, 0.12))
        for _ in range(3):  # a lost reply may fail one goal; the next one must work
            if recovered.level == recovered.OK:
                break
            recovered = send(goal_pub, PointStamped(), "point", (0.2, 0.0, 0.12))
        assert recovered.level == recovered.OK, recovered.message
        reached = {kv.key: float(kv.value) for kv in recovered.values if kv.key in "xyz"}
        assert abs(reached["x"] - 0.2) < 0.002 and abs(reached["z"] - 0.12) < 0.002

        count = len(statuses)
        wait_for(lambda: len(statuses) > count, 5, "a fresh status")
        health = {kv.key: kv.value for kv in statuses[-1].status[0].values}
        assert health["dialect"] == dialect and health["connected"] == "true"
        seen = sum(int(health[k]) for k in ("garbled_lines", "duplicate_replies", "timeouts", "junk_lines",
                                            "late_replies"))
        assert seen > 0, health  # the injected faults were noticed and counted
        assert int(health["refused"]) >= 2
    finally:
        probe.close()
        stop(driver)
        stop(emulator)


@pytest.mark.slow
def test_a_lost_link_and_no_power_are_faults_of_the_learners_env_not_steps(tmp_path):
    """The real driver on the emulated arm: a move whose replies are lost, and a move without the arm's 12 V
    supply, come back with reason link / power, and the learner's env raises a fault (the workspace cuts the
    episode and retries) instead of returning a transition."""
    link = tmp_path / "uarm"
    emulator = EmulatorProcess(link)
    driver = start("-m", "ros_nodes.driver_node", "--ros-args", "-p", f"port:={link}", "-p", "command_timeout_s:=0.3",
                   "-p", "move_timeout_s:=3.0", "-p", "speed_m_per_s:=0.2", "-p", "watchdog_timeout_s:=30.0")
    probe = Probe()
    env = RosReacherEnv(node_name="learner_link_probe", step_timeout_s=30.0)
    try:
        statuses = []
        probe.node.create_subscription(contract.DRIVER_STATUS.type, contract.DRIVER_STATUS.name,
                                       lambda m: statuses.append({kv.key: kv.value for kv in m.status[0].values}),
                                       contract.DRIVER_STATUS.qos_sub)
        wait_for(lambda: env.move_pub.get_subscription_count() > 0 and statuses
                 and statuses[-1].get("state") == "ready", 60, "the driver connected to the emulated arm")
        # The driver's watchdog bound reaches the learner, whose cycle (as fast as ready) fits inside it.
        assert env.check_step_deadline(wait_s=5.0) is None and env.watchdog_timeout_s == 30.0
        emulator.lose_replies()
        with pytest.raises(ArmFault, match="link fault") as fault:
            env.step(np.array([0.5, 0.0, 0.0], np.float32))
        assert "USB cable" in fault.value.action and env.stats["arm_faults"] == 1 and env.stats["steps"] == 0
        emulator.clean()
        emulator.power(False)
        wait_for(lambda: statuses[-1].get("external_power") == "off", 20, "the driver to see the power go")
        with pytest.raises(ArmFault, match="power fault") as fault:
            env.step(np.array([-0.5, 0.0, 0.0], np.float32))
        assert "12 V" in fault.value.action and env.stats["arm_faults"] == 2 and env.stats["steps"] == 0
    finally:
        env.close()
        probe.close()
        stop(driver)
        emulator.stop()


def test_a_port_held_by_another_program_is_one_line_naming_it_and_exit_2():
    master, slave = os.openpty()
    path = os.ttyname(slave)
    holder = serial.Serial(path, exclusive=True)  # this test process holds the port, as uArm Studio would
    try:
        proc = subprocess.run([sys.executable, "-m", "ros_nodes.driver_node", "--ros-args", "-p", f"port:={path}"],
                              capture_output=True, text=True, timeout=60, env=stack_env(), cwd=ROOT)
    finally:
        holder.close()
        os.close(slave)
        os.close(master)
    assert proc.returncode == 2, proc.stderr  # not an abort of the node's threads (-6)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "held by another program" in lines[0], proc.stderr
    assert f"pid {os.getpid()} " in lines[0]

