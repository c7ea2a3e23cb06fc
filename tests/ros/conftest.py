"""Fixtures shared by the ROS tests."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.context import Context

from tests.ros.helpers import FAST_STACK, start, stop


@pytest.fixture
def support_stack(tmp_path):
    """Twin, target, calibration (saved twin map) and reset nodes, without a learner."""
    proc = start("-m", "sslrl", "up", "twin", "--only", "twin,target,calibration,reset", "--quiet",
                 "--log-dir", str(tmp_path / "logs"), *FAST_STACK, "--set", "twin.speed_m_per_s=0.15")
    yield proc
    stop(proc)


@pytest.fixture()
def context():
    """An rclpy context of the test's own, for nodes built in this process."""
    context = Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)
