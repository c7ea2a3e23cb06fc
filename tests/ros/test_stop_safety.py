"""Stop means stop, with real processes on localhost and a CPU-burning process beside them:

- /uarm/stop answers fast while a pump call is pending behind a move (twin) and while a move waits on a lost
  serial reply (the real driver against the emulator); p99 printed;
- a pump call that timed out is cancelled and never executed later;
- the latch refuses moves and pump-on until released (driver + emulator), and switches the pump off;
- SIGTERM and SIGKILL of `sslrl up` leave no node process after 5 s, and the pump off.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
import yaml

from ros_nodes import contract
from tests.ros.emulator_process import EmulatorProcess
from tests.ros.helpers import start, stop, wait_for
from tests.ros.stop_harness import (
    ASIDE,
    GOALS,
    ArmProbe,
    cpu_burners,
    lost_reply_latencies,
    pending_pump_latencies,
    summary,
    timed_call,
)

# Real driver, emulator and twin processes measured beside CPU burners: long, so out of `make test-fast`.
pytestmark = pytest.mark.slow

STOP_P99_S = 0.1  # the target
SAMPLES = 20


def _report(name: str, latencies: list[float]) -> dict:
    stats = summary(latencies)
    print(f"\n{name}: stop latency {json.dumps(stats)}")
    return stats


@pytest.fixture()
def emulator(tmp_path):
    """The emulated 4.x arm in its own process (no physics in the probe's interpreter)."""
    emu = EmulatorProcess(tmp_path / "uarm")
    try:
        yield emu
    finally:
        emu.stop()


def _driver(link: Path, *extra: str):
    return start("-m", "ros_nodes.driver_node", "--ros-args", "-p", f"port:={link}", "-p", "command_timeout_s:=0.3",
                 "-p", "move_timeout_s:=5.0", "-p", "speed_m_per_s:=0.2", "-p", "watchdog_timeout_s:=30.0",
                 *extra)


def test_stop_answers_at_once_while_a_pump_call_is_pending_and_a_timed_out_pump_call_never_runs():
    twin = start("-m", "ros_nodes.twin_node", "--ros-args", "-p", "speed_m_per_s:=0.005", "-p", "raw_rate_hz:=0.0",
                 "-p", "small_rate_hz:=2.0", "-p", "pump_timeout_s:=1.0")
    arm = ArmProbe()
    try:
        arm.wait_ready()
        with cpu_burners(1):
            latencies = pending_pump_latencies(arm, SAMPLES)
        stats = _report("pending pump call (twin, CPU burner)", latencies)
        assert stats["p99_ms"] < STOP_P99_S * 1000, stats

        # A pump call that waits longer than pump_timeout_s behind a move is cancelled and never executed.
        key = arm.send_goal(ASIDE)
        time.sleep(0.3)
        elapsed, reply = timed_call(arm.pump, contract.PUMP.type.Request(data=True))
        assert not reply.success and "cancelled" in reply.message, reply.message
        assert arm.result_for(key, 30).message.startswith("done")
        seen = len(arm.pump_states)
        wait_for(lambda: len(arm.pump_states) >= seen + 5, 10, "idle pump states")
        assert all(state == 0 for _, state in arm.pump_states[seen:]), "the cancelled pump call ran later"
    finally:
        arm.close()
        stop(twin)


def test_stop_answers_at_once_while_a_move_waits_on_a_lost_reply(emulator, tmp_path):
    driver = _driver(emulator.link)
    arm = ArmProbe()
    try:
        arm.wait_ready()
        with cpu_burners(1):
            latencies = lost_reply_latencies(arm, emulator, SAMPLES)
        stats = _report("move waiting on a lost reply (driver + emulator, CPU burner)", latencies)
        assert stats["p99_ms"] < STOP_P99_S * 1000, stats
        assert int(arm.health()["interrupted"]) >= SAMPLES
    finally:
        arm.close()
        stop(driver)


def test_the_watchdog_stops_a_move_waiting_on_a_lost_reply_once(emulator):
    """The issue's flood: a relative move waiting on a lost reply got a stop every 50 ms. Now: one."""
    from geometry_msgs.msg import Vector3Stamped

    driver = start("-m", "ros_nodes.driver_node", "--ros-args", "-p", f"port:={emulator.link}",
                   "-p", "command_timeout_s:=0.3", "-p", "move_timeout_s:=5.0", "-p", "watchdog_timeout_s:=0.3")
    arm = ArmProbe()
    try:
        arm.wait_ready()
        before = arm.health()
        pub = arm.probe.node.create_publisher(contract.MOVE.type, contract.MOVE.name, contract.MOVE.qos_pub)
        wait_for(lambda: pub.get_subscription_count() > 0, 30, "the driver's move subscription")
        emulator.lose_replies()
        msg = Vector3Stamped()
        msg.header.stamp = arm.probe.node.get_clock().now().to_msg()
        msg.vector.x = 0.01
        pub.publish(msg)
        result = arm.result_for(contract.stamp_to_str(msg.header.stamp), 20)
        assert result.message.startswith("interrupted"), result.message
        time.sleep(1.5)  # a flood would show here: 30 more watchdog periods
        emulator.clean()
        after = arm.health()
        assert int(after["watchdog_stops"]) - int(before["watchdog_stops"]) == 1, after
        assert int(after["stops"]) - int(before["stops"]) <= 2, after  # the stop, and at most one re-stop
    finally:
        arm.close()
        stop(driver)


def test_the_latch_refuses_moves_and_pump_on_until_released(emulator):
    driver = _driver(emulator.link)
    arm = ArmProbe()
    try:
        arm.wait_ready()
        assert timed_call(arm.pump, contract.PUMP.type.Request(data=True))[1].success
        wait_for(lambda: emulator.pump_status() != 0, 5, "the emulated pump on")
        _, reply = timed_call(arm.estop, contract.ARM_ESTOP.type.Request())
        assert reply.success and "EMERGENCY STOP ENGAGED" in reply.message, reply.message
        wait_for(lambda: emulator.pump_status() == 0, 5, "the e-stop to switch the pump off")
        wait_for(lambda: arm.latches[-1].level == arm.latches[-1].ERROR, 5, "the latch topic engaged")
        for xyz in GOALS:
            result = arm.result_for(arm.send_goal(xyz))
            assert result.level == result.ERROR and "EMERGENCY STOP ENGAGED" in result.message, result.message
            assert {kv.key: kv.value for kv in result.values}["latch"] == "engaged"
        _, reply = timed_call(arm.pump, contract.PUMP.type.Request(data=True))
        assert not reply.success and "EMERGENCY STOP ENGAGED" in reply.message
        assert timed_call(arm.pump, contract.PUMP.type.Request(data=False))[1].success  # off is always allowed
        health = arm.health()
        assert health["latch"] == "engaged" and health["latch_source"] == "service /uarm/estop"
        assert emulator.pump_status() == 0

        _, reply = timed_call(arm.release, contract.ARM_RELEASE.type.Request())
        assert reply.success and "released" in reply.message
        result = arm.result_for(arm.send_goal(GOALS[1]))
        assert result.level == result.OK, result.message
        assert timed_call(arm.pump, contract.PUMP.type.Request(data=True))[1].success
    finally:
        arm.close()
        stop(driver)


def _node_pids(marker: str) -> list[int]:
    """Processes whose command line names ``marker`` (the stack's own params file)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if marker in cmdline and "ros_nodes." in cmdline:
            pids.append(int(entry.name))
    return pids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGKILL])
def test_killing_sslrl_up_twin_leaves_no_node(tmp_path, signum):
    logs = tmp_path / "logs"
    up = start("-m", "sslrl", "up", "twin", "--only", "twin,reset", "--quiet", "--log-dir", str(logs),
               "--set", "twin.raw_rate_hz=0.0")
    arm = ArmProbe()
    try:
        arm.wait_ready()
        pids = _node_pids(str(logs / "parameters.yaml"))
        assert len(pids) == 2, pids
        os.kill(up.pid, signum)
        wait_for(lambda: not any(_alive(p) for p in pids), 5, f"every node to exit after {signum.name} of sslrl up")
        up.wait(timeout=10)
    finally:
        arm.close()
        stop(up)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGKILL])
def test_killing_sslrl_up_leaves_no_node_and_the_pump_off(emulator, tmp_path, signum):
    stack = tmp_path / "stack.yaml"
    stack.write_text(yaml.safe_dump({
        "nodes": {"uarm_driver": {"module": "ros_nodes.driver_node"}},
        "parameters": {"uarm_driver": {"port": str(emulator.link), "command_timeout_s": 0.5}}}))
    logs = tmp_path / "logs"
    up = start("-m", "sslrl", "up", str(stack), "--quiet", "--log-dir", str(logs))
    arm = ArmProbe()
    try:
        arm.wait_ready()
        assert timed_call(arm.pump, contract.PUMP.type.Request(data=True))[1].success
        wait_for(lambda: emulator.pump_status() != 0, 5, "the emulated pump on")
        pids = _node_pids(str(logs / "parameters.yaml"))
        assert len(pids) == 1, pids
        os.kill(up.pid, signum)
        t0 = time.monotonic()
        wait_for(lambda: not any(_alive(p) for p in pids), 5, f"every node to exit after {signum.name} of sslrl up")
        wait_for(lambda: emulator.pump_status() == 0, max(0.1, 5 - (time.monotonic() - t0)),
                 "the pump to be off")
        up.wait(timeout=10)
        if signum == signal.SIGTERM:
            assert up.returncode == 128 + signal.SIGTERM, up.returncode
    finally:
        arm.close()
        stop(up)


def test_a_node_exits_when_its_parent_dies(tmp_path):
    """The twin node started by a shell that is then SIGKILLed: no `sslrl up` in between, only the node's own
    parent-death handling."""
    pidfile = tmp_path / "pid"
    shell = start("-c", f"import os, subprocess, sys; p = subprocess.Popen([sys.executable, '-m', "
                  f"'ros_nodes.twin_node', '--ros-args', '-p', 'raw_rate_hz:=0.0']); "
                  f"open({str(pidfile)!r}, 'w').write(str(p.pid)); p.wait()")
    arm = ArmProbe()
    try:
        arm.wait_ready()
        pid = int(pidfile.read_text())
        shell.kill()
        shell.wait()
        wait_for(lambda: not _alive(pid), 5, "the orphaned twin node to exit")
    finally:
        arm.close()
        stop(shell)


def test_unknown_and_integer_parameters():
    proc = start("-m", "ros_nodes.twin_node", "--ros-args", "-p", "bogus:=1", "-p", "speed_m_per_s:=0.2")
    out = proc.communicate(timeout=120)[0]
    assert proc.returncode == 2, out[-2000:]
    assert "unknown parameter(s) bogus" in out and "speed_m_per_s" in out and "Traceback" not in out



def test_the_pump_switches_itself_off_after_pump_max_on_s(emulator):
    driver = _driver(emulator.link, "-p", "pump_max_on_s:=1")
    arm = ArmProbe()
    try:
        arm.wait_ready()
        assert timed_call(arm.pump, contract.PUMP.type.Request(data=True))[1].success
        t_on = time.monotonic()
        wait_for(lambda: emulator.pump_status() != 0, 5, "the emulated pump on")
        wait_for(lambda: emulator.pump_status() == 0, 10, "the pump-on limit to switch the pump off")
        assert time.monotonic() - t_on > 0.9
        assert int(arm.health()["pump_timeouts"]) == 1
    finally:
        arm.close()
        stop(driver)
