"""Fixtures shared by the ROS tests."""

from __future__ import annotations

import pytest

from tests.ros.helpers import FAST_STACK, start, stop


@pytest.fixture
def support_stack(tmp_path):
    """Twin, target, calibration (saved twin map) and reset nodes, without a learner."""
    proc = start("-m", "sslrl", "up", "twin", "--only", "twin,target,calibration,reset", "--quiet",
                 "--log-dir", str(tmp_path / "logs"), *FAST_STACK, "--set", "twin.speed_m_per_s=0.15")
    yield proc
    stop(proc)
