"""`sslrl estop | resume | status --robot-host HOST [--network wifi]` on the learner host: the same link
environment as `sslrl up --robot-host` (ros_nodes.launcher.network_environment), in place when rclpy starts.
rclpy.init is stopped there, so that no discovery traffic leaves this machine."""

from __future__ import annotations

import os

import pytest

from ros_nodes.launcher import NETWORK_PROFILES, network_environment
from sslrl.cli import main


class Started(Exception):
    """rclpy.init was reached: the environment it would have run with is recorded."""


@pytest.fixture
def rclpy_start(monkeypatch):
    import rclpy

    monkeypatch.setattr(os, "environ", dict(os.environ))  # the commands write the link into it: keep ours
    seen: list[dict[str, str]] = []

    def init(*args, **kwargs):
        seen.append(dict(os.environ))
        raise Started

    monkeypatch.setattr(rclpy, "init", init)
    return seen


@pytest.mark.parametrize("command", [["estop"], ["resume"], ["status", "--seconds", "0.5"]])
def test_the_robot_host_and_network_reach_rclpy(rclpy_start, command):
    with pytest.raises(Started):
        main([*command, "--robot-host", "192.0.2.7", "--network", "wifi"])
    env = rclpy_start[-1]
    assert env["ROS_STATIC_PEERS"] == "192.0.2.7" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(NETWORK_PROFILES["wifi"])
    assert {k: env[k] for k in network_environment("wifi", ["192.0.2.7"])} == network_environment("wifi", ["192.0.2.7"])
    with pytest.raises(Started):  # --robot-host alone: lan, as `sslrl up --robot-host`
        main([*command, "--robot-host", "192.0.2.7"])
    assert rclpy_start[-1]["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(NETWORK_PROFILES["lan"])


def test_without_them_the_loopback_profile_stays_and_a_bad_network_is_refused(rclpy_start, capsys):
    before = dict(os.environ)
    with pytest.raises(Started):
        main(["estop"])
    env = rclpy_start[-1]
    assert env.get("ROS_STATIC_PEERS") == before.get("ROS_STATIC_PEERS")
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == before["ROS_AUTOMATIC_DISCOVERY_RANGE"]
    with pytest.raises(SystemExit) as refused:
        main(["status", "--network", "satellite"])
    assert refused.value.code == 2 and "--network: invalid choice: 'satellite'" in capsys.readouterr().err
