"""The stack split over a network (issue 28): the roles of ``sslrl up``, the network profiles and ``doctor
--network``, and the two sides run in two network namespaces joined by a veth pair, with the link cut mid-episode.

The namespaces hold the only addresses (10.228.x.y on the veth pair, nothing routed): no traffic leaves them.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from argparse import Namespace
from pathlib import Path

import pytest

from ros_nodes.launcher import NETWORK_PROFILES, load_stack, network_environment, role_specs, stack_environment
from sslrl.bringup.network import check_kernel_buffers, network_checks
from sslrl_core.checkpoint import load_checkpoint
from sslrl_core.logger import read_jsonl
from tests.ros.helpers import ROOT, stack_env, wait_for
from tests.ros.netns import ROBOT_ADDRESS, NamespacesUnavailable, make_two_hosts
from tests.ros.netns import ip as _ip


def test_the_robot_role_keeps_the_hardware_side_and_the_learner_role_the_learner():
    specs = load_stack("twin")
    assert [s.name for s in role_specs(specs, "robot")] == ["twin", "target", "calibration", "reset"]
    assert [s.name for s in role_specs(specs, "learner")] == ["learner"]
    assert role_specs(specs, "all") == specs
    assert [s.name for s in role_specs(load_stack("robot"), "robot")] == [
        "top_camera", "front_camera", "uarm_driver", "target", "calibration", "reset"]
    with pytest.raises(ValueError, match="--role robot: the stack has no robot node"):
        role_specs(load_stack("learner"), "robot")


def test_the_role_follows_from_the_options_and_wrong_combinations_are_one_line():
    from sslrl.up_cli import up_role

    def args(**given):
        base = {"role": None, "robot_host": None, "learner_host": None, "calibrate": False,
                "allow_clock_offset": False}
        return Namespace(**{**base, **given})

    assert up_role(args(), load_stack("twin")) == "all"
    assert up_role(args(robot_host="10.0.0.1"), load_stack("twin")) == "learner"
    assert up_role(args(), load_stack("learner")) == "learner"  # the learner-only stack
    assert up_role(args(role="robot", learner_host="10.0.0.2"), load_stack("robot")) == "robot"
    for given, message in ((args(role="robot", robot_host="h"), "--robot-host is the learner side's option"),
                           (args(learner_host="h"), "--learner-host is the robot side's option"),
                           (args(robot_host="h", calibrate=True), "--calibrate runs on the robot side"),
                           (args(role="robot", allow_clock_offset=True), "--allow-clock-offset is the learner")):
        with pytest.raises(ValueError, match=message):
            up_role(given, load_stack("twin"))


def test_a_network_profile_replaces_the_loopback_setup_in_the_nodes_environment():
    shell = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "FASTRTPS_DEFAULT_PROFILES_FILE": "/elsewhere.xml"}
    env = stack_environment(shell, network=network_environment("wifi", ["10.0.0.1", "robot.local"]))
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(NETWORK_PROFILES["wifi"])
    assert env["ROS_STATIC_PEERS"] == "10.0.0.1;robot.local"
    assert stack_environment(shell)["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"  # one host: as before


def test_doctor_network_checks_the_shipped_profiles_and_names_what_is_wrong(tmp_path):
    for network in NETWORK_PROFILES:
        results = network_checks(network, None)
        assert [r.name for r in results] == [f"profile {network}", "profile loads", "kernel socket buffers"]
        assert results[0].ok and "UDPv4 only, buffers 4194304 B receive" in results[0].detail
        assert results[1].ok, results[1].detail  # Fast DDS reported no XML error
    shm = tmp_path / "shm.xml"
    shm.write_text(NETWORK_PROFILES["lan"].read_text().replace("<type>UDPv4</type>", "<type>SHM</type>"))
    assert "declares transports ['SHM']" in network_checks("lan", None, profile=shm)[0].detail
    unknown = tmp_path / "unknown.xml"
    unknown.write_text(NETWORK_PROFILES["lan"].read_text().replace("sendBufferSize>", "sendBufferSizeX>"))
    loads = network_checks("lan", None, profile=unknown)[1]
    assert not loads.ok and "XMLPARSER Error" in loads.detail and "sendBufferSizeX" in loads.detail
    sysctl = tmp_path / "sysctl"
    sysctl.mkdir()
    (sysctl / "rmem_max").write_text("212992\n")
    (sysctl / "wmem_max").write_text("4194304\n")
    kernel = check_kernel_buffers(4194304, 4194304, sysctl)
    assert not kernel.ok and "net.core.rmem_max is 212992 < 4194304" in kernel.detail
    assert "sysctl -w net.core.rmem_max=4194304 net.core.wmem_max=4194304" in kernel.fix


# ------------------------------------------------------------------------------------ two namespaces
@pytest.fixture
def two_hosts():
    """(robot namespace, learner namespace, the robot side's veth): two network namespaces joined by a veth pair."""
    try:
        hosts = make_two_hosts(f"{os.getpid() % 100000}")
    except NamespacesUnavailable as exc:
        pytest.skip(str(exc))
    try:
        yield hosts.robot, hosts.learner, hosts.veth_robot
    finally:
        hosts.remove()


def _in_namespace(ns: str, *args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=stack_env(), cwd=ROOT, **kwargs)


def _stop(proc: subprocess.Popen) -> str:
    if proc.poll() is None:
        proc.terminate()  # SIGTERM: the launcher stops its nodes (pump off, arm stopped)
    try:
        return proc.communicate(timeout=30)[0] or ""
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[0] or ""


TWIN_FAST = ["--set", "twin.real_time=false", "--set", "twin.small_size=48"]
"""The renders stay at their rates (raw 5 Hz, small 10 Hz): faster ones starve the twin's physics on 2 cores."""
LEARNER_FAST = ["--set", "learner.seed_steps=1000", "--set", "learner.batch_size=8", "--set",
                "learner.hidden_dim=32", "--set", "learner.episode_steps=50", "--set", "learner.eval_every=0",
                "--set", "learner.eval_episodes=1", "--set", "learner.image_size=48", "--set",
                "learner.crop_size=40", "--set", "learner.fault_backoff_s=0.5", "--set", "learner.step_timeout_s=3",
                "--set", "learner.step_period_s=0.1"]
"""Random actions only (no update: the link is under test, not the learning), 50-step episodes of at least 5 s
(a 0.1 s control period), so that a cut 1 s into one falls inside it; a step waits 3 s at most, so that the 5 s
cut surely cuts its episode."""

ESTOP_COUNT = ("import rclpy, time; rclpy.init(); n = rclpy.create_node('estop_count'); t = time.monotonic() + 10\n"
               "while time.monotonic() < t and n.count_services('/estop') == 0: time.sleep(0.2)\n"
               "time.sleep(1.0); print('estop servers', n.count_services('/estop'), n.count_services('/resume'))")


@pytest.mark.slow
def test_robot_and_learner_on_two_hosts_run_200_steps_and_ride_through_a_5_s_link_cut(tmp_path, two_hosts):
    robot_ns, learner_ns, veth_robot = two_hosts
    run, logs = tmp_path / "run", tmp_path / "logs"
    robot = _in_namespace(robot_ns, "-m", "sslrl", "up", "twin", "--role", "robot", "--quiet", "--log-dir",
                          str(logs / "robot"), *TWIN_FAST)
    learner = None
    try:
        doctor = subprocess.run(["ip", "netns", "exec", learner_ns, sys.executable, "-m", "sslrl", "doctor",
                                 "--network", "lan", "--peer", ROBOT_ADDRESS, "--peer-seconds", "30"],
                                capture_output=True, text=True, env=stack_env(), cwd=ROOT, timeout=90)
        assert doctor.returncode == 0, doctor.stdout + doctor.stderr
        assert f"peer {ROBOT_ADDRESS}: answers" in doctor.stdout  # (a WARN: a loaded host may measure badly)
        learner = _in_namespace(learner_ns, "-m", "sslrl", "up", "twin", "--robot-host", ROBOT_ADDRESS, "--quiet",
                                "--log-dir", str(logs / "learner"), "--set", f"learner.out={run}",
                                "--set", "learner.steps=200", *LEARNER_FAST)
        link_env = stack_environment(stack_env(), network=network_environment("lan", [ROBOT_ADDRESS]))
        count = subprocess.run(["ip", "netns", "exec", learner_ns, sys.executable, "-c", ESTOP_COUNT],
                               capture_output=True, text=True, env=link_env, cwd=ROOT, timeout=60)
        assert "estop servers 1 1" in count.stdout, count.stdout + count.stderr  # the robot host's, only
        learner_log, reset_log = logs / "learner" / "learner.log", logs / "robot" / "reset.log"
        wait_for(lambda: reset_log.exists() and "calls 2," in reset_log.read_text(), 300,
                 "the learner's first episode and second reset over the link")
        time.sleep(1.0)  # into the second episode
        cut_at, cut_wall = time.monotonic(), time.time()
        _ip("-n", robot_ns, "link", "set", veth_robot, "down")
        time.sleep(5.0)
        _ip("-n", robot_ns, "link", "set", veth_robot, "up")
        try:
            out = learner.communicate(timeout=300)[0]
        except subprocess.TimeoutExpired:
            raise AssertionError(f"the learner did not finish after the cut:\n{_stop(learner)[-3000:]}") from None
        assert learner.returncode == 0, out[-3000:] + learner_log.read_text()[-3000:]
        print(f"learner finished {time.monotonic() - cut_at:.1f} s after the cut")
    finally:
        if learner is not None:
            _stop(learner)
        robot_out = _stop(robot)
    text = learner_log.read_text()
    offset = re.search(r"learner: clock offset to \S+: ([+-][\d.]+) ms \(robot - learner, \+- ([\d.]+) ms", text)
    assert offset, text[-2000:]
    assert abs(float(offset.group(1))) <= float(offset.group(2)) + 0.5  # one kernel, one clock: 0 within the bound
    faults = read_jsonl(run / "faults.jsonl")
    assert faults and faults[0]["where"] == "step", faults  # the step in flight timed out: not a transition
    assert all(not f.get("needs_operator") for f in faults), faults  # ridden through by itself, no person
    episodes = read_jsonl(run / "train.jsonl")
    cut = [e for e in episodes if e.get("cut_by_fault")]
    assert cut and cut[0]["episode"] >= 2 and 0 < cut[0]["episode_length"] < 50, episodes  # cut mid-episode
    saved = load_checkpoint(run / "checkpoint.pt")["counters"]
    assert saved["env_steps"] == 200
    assert saved["replay_transitions"] == 200  # every step stored once: none twice, none lost
    done = 0
    for episode in episodes:  # the env step count grows by exactly the stored steps of each episode, the cut one too
        done += episode["episode_length"]
        assert episode["step"] == done, episodes
    assert 0 <= 200 - done < 50  # the run ends inside its last episode, which is stored but not logged
    for log in [*(logs / "robot").glob("*.log"), learner_log]:
        assert "Traceback" not in log.read_text(), log.name
    assert "Traceback" not in robot_out, robot_out[-2000:]
    # The robot side noticed the silence on its own during the cut (its watchdog, two bounds after the last
    # move; the bounded move in flight had ended by itself, so the arm held still with nothing to stop).
    silences = [float(t) for t in re.findall(r"\[(\d+\.\d+)\] \[twin\]: watchdog: no command for [\d.]+ s after the "
                                             r"last relative move", (logs / "robot" / "twin.log").read_text())]
    assert any(cut_wall < t < cut_wall + 5.0 for t in silences), (cut_wall, silences)
    print(f"faults over the cut: {[f['where'] + ': ' + f.get('error', '')[:100] for f in faults]}")
    print(Path(logs / "robot" / "twin.log").read_text()[-1500:])
