"""Shared fixtures for the twin tests: one fast-render twin per module (building one costs ~0.1 s)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from sim_twin import TwinConfig, UArmTwin  # noqa: E402


@pytest.fixture(scope="module")
def twin() -> UArmTwin:
    arm = UArmTwin(TwinConfig(fast_render=True), seed=0)
    yield arm
    arm.close()


@pytest.fixture()
def fresh_twin(twin: UArmTwin) -> UArmTwin:
    twin.reset()
    return twin
